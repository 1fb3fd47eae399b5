"""Render a shot on a Ray cluster: ``python -m nimbus.farm render SCENE ...``.

Each task renders one frame, or one crop of a frame, through the Python
package (``nimbus.render(..., frame=F, crop=C)``), and writes it as an EXR;
a frame cut into tiles is then assembled by ``nimbus.merge``, which gives
exactly the whole render (every pixel of a crop is the whole render's).
The scheduling is Ray's: without ``--address`` Ray starts a local cluster
of ``--workers`` CPUs on this machine, with it the job joins that cluster.

A task whose worker dies is retried by Ray (``max_retries``); a retried
task renders the same pixels (the render depends only on the scene, the
seed, the pixel and the sample index), so the output is bit-identical to
a run without failures. Ray is an optional extra: ``pip install
"./python[farm]"``.

Usage::

    python -m nimbus.farm render shot.toml --frames 1-24 --tiles 4 \\
        --workers 8 -o renders/shot.$F4.exr

``-o`` may hold frame tokens (``$F``, ``$F4``, ``####``); without ``-o`` the
scene's own ``[output] exr`` is used. Progress is one line per finished
task (frame and tile) and per merged frame.
"""

import argparse
import os
import sys
import time

import nimbus

# How many times Ray re-runs a task whose worker died.
MAX_RETRIES = 3


def _render_task(scene, frame, crop, output, overrides, kill_marker):
    """One task: render `frame` (or its `crop`) and write it to `output`.

    `kill_marker` is fault injection for the retry test: the first task to
    find that file missing creates it and kills its own worker process.
    """
    if kill_marker is not None and not os.path.exists(kill_marker):
        open(kill_marker, "w").close()
        os._exit(1)
    img = nimbus.render(scene, frame=frame, crop=crop, threads=1, **overrides)
    img.write(output)
    return output


def _tasks(args, overrides):
    """The job, per frame: (frame, [(frame, crop, tile output)], output)."""
    frames = nimbus.parse_frames(args.frames) if args.frames else [None]
    plan = []
    for frame in frames:
        info = nimbus.scene_info(args.scene, frame=frame, **overrides)
        if args.output is not None:
            out = nimbus.resolve_frame(args.output, frame)
        else:
            out = info["exr"]
        if out is None:
            raise SystemExit(f"error: {args.scene}: no EXR output (pass -o or set [output] exr)")
        if args.tiles > 1:
            crops = nimbus.tile_crops(info["width"], info["height"], args.tiles)
            parts = [(frame, c, nimbus.tile_output(out, i)) for i, c in enumerate(crops)]
        else:
            parts = [(frame, None, out)]
        plan.append((frame, parts, out))
    return plan


def _set_item(kv):
    """`KEY=VALUE` as `nimbus render --set` reads it: the value as JSON
    (numbers, booleans, arrays), else as a bare string."""
    import json

    key, _, value = kv.partition("=")
    try:
        return key, json.loads(value)
    except ValueError:
        return key, value


def render(args):
    import ray

    overrides = {}
    if args.spp is not None:
        overrides["spp"] = args.spp
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.set:
        overrides["set"] = dict(_set_item(kv) for kv in args.set)
    scene = os.path.abspath(args.scene)
    args.scene = scene
    if args.output is not None:
        args.output = os.path.abspath(args.output)
    try:
        plan = _tasks(args, overrides)
    except (nimbus.SceneError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1

    if args.address:
        ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_render_task)
    started = time.time()
    pending = {}
    for frame, parts, _ in plan:
        for i, (f, crop, out) in enumerate(parts):
            ref = task.remote(scene, f, crop, out, overrides, args.kill_one_worker)
            pending[ref] = (f, i, len(parts))
    failed = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            f, i, n = pending.pop(ref)
            label = f"frame {f}" if f is not None else "image"
            try:
                ray.get(ref)
                print(f"{label} tile {i + 1}/{n} done ({time.time() - started:.1f} s)", file=sys.stderr)
            except Exception as e:  # the task's own error, after Ray's retries
                failed.append(f)
                print(f"error: {label} tile {i + 1}/{n}: {e}", file=sys.stderr)
    for frame, parts, out in plan:
        if frame in failed or len(parts) == 1:
            continue
        inputs = [p for _, _, p in parts]
        report = nimbus.merge(inputs, out)
        for p in inputs:
            os.remove(p)
        label = f"frame {frame}" if frame is not None else "image"
        print(f"{label}: merged {report['crops']} tiles into {out}", file=sys.stderr)
    ray.shutdown()
    return 1 if failed else 0


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m nimbus.farm", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene's frames and tiles on Ray")
    r.add_argument("scene")
    r.add_argument("--frames", help="A-B[xSTEP]")
    r.add_argument("--tiles", type=int, default=1, help="crops per frame (bands of rows)")
    r.add_argument("--workers", type=int, default=os.cpu_count(), help="CPUs of a local cluster")
    r.add_argument("--address", help="join this Ray cluster instead of starting one")
    r.add_argument("-o", "--output", help="the EXR per frame (frame tokens allowed)")
    r.add_argument("--spp", type=int)
    r.add_argument("--seed", type=int)
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="as nimbus render --set")
    r.add_argument("--kill-one-worker", metavar="MARKER", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.tiles < 1:
        p.error("--tiles must be at least 1")
    return render(args)


if __name__ == "__main__":
    sys.exit(main())
