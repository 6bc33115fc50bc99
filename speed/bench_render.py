"""Rendering speed: frames per second at the default size, by stage.

    python speed/bench_render.py [--frames 150] [--width 640 --height 480]

Records a run of NSA on the unicycle once, then times drawing its frames (scene, ghost,
trail, OpenGL render, caption), and encoding them to H.264. Which OpenGL is used comes from
MUJOCO_GL (default egl); on a machine without a GPU that is Mesa's software renderer.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from nsa.benchmark import default_benchmark
from nsa.outputs import video
from nsa.systems import get_system


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=150)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    args = p.parse_args()

    system = get_system("unicycle")()
    benchmark = default_benchmark(get_system("unicycle"))
    target, fps = benchmark.target_state(system), 30.0
    start = time.perf_counter()
    rec = video.record(
        system,
        benchmark.build_controllers()["nsa"],
        benchmark.initial_states(system)[0],
        target,
        (args.frames - 1) / fps,
        benchmark.tolerances(system),
        fps,
    )
    t_record = time.perf_counter() - start
    renderer = video.open_renderer(system.model, args.width, args.height)

    start = time.perf_counter()
    frames = list(video.frames([rec], system, target, renderer))
    t_draw = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        video.write(Path(tmp) / "benchmark.mp4", frames, fps)
        t_encode = time.perf_counter() - start
    renderer.close()

    n = len(frames)
    print(
        f"MUJOCO_GL={os.environ['MUJOCO_GL']}, {args.width}x{args.height}, {n} frames "
        f"({n / fps:.1f} s of simulated time), {os.cpu_count()} CPUs"
    )
    print(f"  simulate and record: {t_record:6.2f} s")
    print(f"  draw:                {t_draw:6.2f} s  {n / t_draw:7.1f} frames/s")
    print(f"  encode (H.264):      {t_encode:6.2f} s  {n / t_encode:7.1f} frames/s")
    print(f"  draw + encode:                  {n / (t_draw + t_encode):7.1f} frames/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
