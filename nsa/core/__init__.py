"""The foundations every layer above uses: the one error hierarchy, per-point compiled code
and its cache, the OpenGL guard on importing MuJoCo, per-point linear algebra, the
registries of plug-ins, where the package's files live, and provenance. Nothing here knows
a system, a controller or a benchmark (docs/architecture.md)."""
