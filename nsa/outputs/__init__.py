"""What people look at, made from a run: figures (plots), tables grouped by a swept value
(groups) and videos (video, which runs the closed loop again to record its poses)
(docs/architecture.md)."""
