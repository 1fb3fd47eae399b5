"""Render a shot on a Ray cluster: ``python -m nimbus.farm render SCENE ...``.

Each task renders one frame, or one crop of a frame, through the Python
package (``nimbus.render(..., frame=F, crop=C)``), and writes it as an EXR;
a frame cut into tiles is then assembled by ``nimbus.merge``, which gives
exactly the whole render (every pixel of a crop is the whole render's).
The scheduling is Ray's: without ``--address`` Ray starts a local cluster
of ``--workers`` CPUs on this machine, with it the job joins that cluster.

The options are ``nimbus render``'s, with the same names, meanings and
error messages (the command line is parsed by the same definitions,
``nimbus::render::Flags``): ``--spp``, ``--res``, ``--seed``,
``--threads``, ``-o``, ``--set``, ``--quality``, ``--target-error``,
``--min-spp``, ``--max-spp``, ``--time-limit``, ``--preview``,
``--field-level``, ``--crop``, ``--frame``, ``--frames``, ``--tiles``,
``--plain`` and ``--quiet``; each frame renders as ``nimbus render`` with
those options would render it. The farm's own: ``--workers`` and
``--address``. ``--threads N`` (default 1) is each task's render threads,
and the task reserves N of the cluster's CPUs (``0``, all the cores of the
task's machine, reserves one). ``--crop`` renders that window of each
frame (it does not combine with ``--tiles``).

A task whose worker dies is retried by Ray (``max_retries``); a retried
task renders the same pixels (the render depends only on the scene, the
seed, the pixel and the sample index), so the output is bit-identical to
a run without failures. Ray is an optional extra: ``pip install
"./python[farm]"``.

Usage::

    python -m nimbus.farm render shot.toml --frames 1-24 --tiles 4 \\
        --res 1280x720 --spp 64 --workers 8 -o renders/shot.$F4.exr

``-o`` may hold frame tokens (``$F``, ``$F4``, ``####``) and must name an
EXR (the farm writes EXR frames); without ``-o`` the scene's own
``[output] exr`` is used. Progress is one line per finished task (frame
and tile) and per merged frame; ``--quiet`` prints only errors.
"""

import os
import sys
import time

import nimbus
from nimbus import _nimbus

# How many times Ray re-runs a task whose worker died.
MAX_RETRIES = 3


def _render_task(scene, frame, crop, output, kwargs, kill_marker):
    """One task: render `frame` (or its `crop`) with the render keyword
    arguments `kwargs` and write it to `output`.

    `kill_marker` is fault injection for the retry test: the first task to
    find that file missing creates it and kills its own worker process.
    """
    if kill_marker is not None and not os.path.exists(kill_marker):
        open(kill_marker, "w").close()
        os._exit(1)
    img = nimbus.render(scene, frame=frame, crop=crop, **kwargs)
    img.write(output)
    return output


class JobError(Exception):
    """A job that cannot run, with the message to print."""


def _frames(job):
    """The frames to render: `--frames`, else `--frame` (or the scene's)."""
    if job["frames"] is None:
        return [job["frame"]]
    try:
        return nimbus.parse_frames(job["frames"])
    except ValueError as e:
        raise JobError(f"error: --frames: {e}") from None


def _plan(job, scene, kwargs, crop):
    """The job, per frame: (frame, [(frame, crop, tile output)], output)."""
    plan = []
    written = set()
    for frame in _frames(job):
        info = nimbus.scene_info(scene, frame=frame, crop=crop, **kwargs)
        out = info["exr"]
        if out is None:
            raise JobError(f"error: {job['scene']}: farm tasks need an EXR output ([output] exr or -o FILE.exr)")
        if out in written:
            raise JobError(
                f"error: frame {frame if frame is not None else '-'}: {out} was written by an earlier frame "
                "(put $F4 or #### in the output path)"
            )
        written.add(out)
        if job["tiles"] > 1:
            crops = nimbus.tile_crops(info["width"], info["height"], job["tiles"])
            parts = [(frame, c, nimbus.tile_output(out, i)) for i, c in enumerate(crops)]
        else:
            parts = [(frame, crop, out)]
        plan.append((frame, parts, out))
    return plan


def render(job):
    """Runs a parsed `render` job (`_nimbus._farm_args`); the exit status."""
    import ray

    kwargs = dict(job["render"])
    # Ray's workers need not share this working directory.
    scene = os.path.abspath(job["scene"])
    if "output" in kwargs:
        if kwargs["output"].lower().endswith(".png"):
            print(f"error: -o {kwargs['output']}: the farm writes EXR frames (-o FILE.exr)", file=sys.stderr)
            return 1
        kwargs["output"] = os.path.abspath(kwargs["output"])
    crop = kwargs.pop("crop", None)
    if crop is not None and job["tiles"] > 1:
        print("error: --crop and --tiles do not combine (the tiles are crops)", file=sys.stderr)
        return 1
    kwargs.setdefault("threads", 1)
    cpus = max(kwargs["threads"], 1)
    say = (lambda *a: None) if job["quiet"] else (lambda m: print(m, file=sys.stderr))
    try:
        plan = _plan(job, scene, kwargs, crop)
    except JobError as e:
        print(e, file=sys.stderr)
        return 1
    except (nimbus.SceneError, ValueError, TypeError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1

    if job["address"]:
        ray.init(address=job["address"], include_dashboard=False, log_to_driver=False)
    else:
        ray.init(num_cpus=job["workers"] or os.cpu_count(), include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=cpus, max_retries=MAX_RETRIES)(_render_task)
    started = time.time()
    pending = {}
    for _, parts, _ in plan:
        for i, (f, c, out) in enumerate(parts):
            ref = task.remote(scene, f, c, out, kwargs, job["kill_one_worker"])
            pending[ref] = (f, i, len(parts))
    failed = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            f, i, n = pending.pop(ref)
            label = f"frame {f}" if f is not None else "image"
            try:
                ray.get(ref)
                say(f"{label} tile {i + 1}/{n} done ({time.time() - started:.1f} s)")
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
        say(f"{label}: merged {report['crops']} tiles into {out}")
    ray.shutdown()
    return 1 if failed else 0


def main(argv=None):
    """`python -m nimbus.farm ARGS`: parses `argv` (default: the command
    line) as `nimbus render` parses its flags, runs the job; the exit
    status (2 for a command-line error, as `nimbus render`)."""
    job = _nimbus._farm_args(list(sys.argv[1:] if argv is None else argv))
    if "exit" in job:
        stream = sys.stderr if job["stderr"] else sys.stdout
        stream.write(job["message"] if job["message"].endswith("\n") else job["message"] + "\n")
        return job["exit"]
    return render(job)


if __name__ == "__main__":
    sys.exit(main())
