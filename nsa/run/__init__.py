"""The run: the closed loop on a whole grid in one mujoco.batch.Batch (rollout, lanes), what
it measures (metrics, marginal), a sweep of a benchmark's controllers and its summary, its
results as data, and chunked sweeps on a back end (chunks, manifest, scale, backends). It
reads benchmarks, systems and controllers from the layers below and draws nothing
(docs/architecture.md)."""
