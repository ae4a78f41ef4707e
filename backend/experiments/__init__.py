"""Protocols that run unattended (issue #20): a declarative list of trials (:mod:`.spec`),
run one repeat at a time as ordinary runs of the :class:`~backend.loop.runner.Runner`
(:mod:`.runner`), with their progress (:mod:`.progress`) and report (:mod:`.report`)."""
