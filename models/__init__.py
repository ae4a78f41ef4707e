"""The DQN local escape controller: env, training, evaluation and runtime inference."""
