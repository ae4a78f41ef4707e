"""FastAPI service, perception, CLI and the per-frame pipeline."""
