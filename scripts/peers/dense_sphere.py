#!/usr/bin/env python3
"""examples/dense_sphere.toml with Nimbus and Mitsuba 3 side by side, in one run on this machine.

  python3 scripts/peers/dense_sphere.py [--nimbus PATH] [--spp 64] [--cases ms,ss] [--seeds 1]
                                        [--ref-spp 2048] [--cache DIR] [--set key=value ...]
                                        [--json out.json]

Run it from the project root after `cargo build --release`. For each case (ms: multiple
scattering, the scene's max_volume_bounces; ss: single scattering, max_volume_bounces 1 /
Mitsuba max_depth 2) it renders the scene with Nimbus and with Mitsuba 3 (llvm_ad_rgb, volpath;
the scene dict comes from the TOML's own numbers, dense_sphere_mitsuba.py) at the same spp, one
after the other, and prints for each: time, RMSE against a high-spp Mitsuba reference, the
per-channel means (with standard errors over --seeds independent renders, when > 1), their
difference from the reference's in percent, efficiency 1/(RMSE^2 t) and the ratio
Nimbus/Mitsuba of the efficiencies; then the same RMSE, means and efficiencies outside the
pixels that may see the light directly ("medium": the light's own pixels, radiance 30 seen
through the haze by a pass-or-collide free flight in both renderers, dominate the image's mean
and RMSE). Timings on a shared
machine vary from run to run; the ratio from one run is what to compare.

Times: Nimbus's is the `render` line of its summary; Mitsuba's excludes scene loading and its
first-run kernel compilation (an untimed 1-spp warm-up). The time is the best of the --seeds
renders (each is the same work; the least disturbed one on a shared machine), the RMSE that of
the first seed's image.

The reference is rendered once per (scene numbers, case, --ref-spp, Mitsuba version) in chunks
of 256 spp with their own seeds and cached under --cache (default:
$CARGO_TARGET_DIR/peers/dense_sphere, else target/peers/dense_sphere), with the chunks' means
so that its own standard error is known. 2048 spp at 240x150 takes several minutes per case on
two cores.

Set-up (once per machine): ../shared/peers/README.md (Mitsuba 3.9.1, drjit, numpy, libllvm19).
"""
import argparse
import hashlib
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import dense_sphere_mitsuba as dsm  # noqa: E402

LLVM19 = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
CHUNK = 256


def load_exr(path):
    import numpy as np
    import mitsuba as mi
    return np.array(mi.Bitmap(path), dtype=np.float64)[..., :3]


def depth_of(case, s):
    return 2 if case == "ss" else s["max_volume_bounces"] + 1


def mitsuba_scene(s, vol, case, spp, seed=0):
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    return mi.load_dict(dsm.scene_dict(s, vol, max_depth=depth_of(case, s), spp=spp, seed=seed))


def mitsuba_render(scene, spp, seed):
    import numpy as np
    import mitsuba as mi
    t0 = time.perf_counter()
    img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float64)[..., :3]
    return time.perf_counter() - t0, img


def reference(s, vol, case, ref_spp, cache):
    """(mean image, per-chunk channel means) of a --ref-spp Mitsuba render, cached."""
    import numpy as np
    import mitsuba as mi
    key_src = json.dumps({k: v for k, v in s.items() if k not in ("path", "raw")}, sort_keys=True)
    with open(s["raw"], "rb") as f:
        raw_hash = hashlib.sha256(f.read()).hexdigest()
    key = hashlib.sha256(f"{key_src}|{raw_hash}|{case}|{ref_spp}|{mi.__version__}|{CHUNK}".encode())
    path = os.path.join(cache, f"ref_{case}_{ref_spp}_{key.hexdigest()[:16]}.npz")
    if os.path.exists(path):
        z = np.load(path)
        return z["image"], z["chunk_means"]
    os.makedirs(cache, exist_ok=True)
    chunks = max(1, ref_spp // CHUNK)
    scene = mitsuba_scene(s, vol, case, CHUNK)
    acc, means = None, []
    t0 = time.perf_counter()
    for k in range(chunks):
        _, img = mitsuba_render(scene, CHUNK, 1_000_000 + k)
        acc = img if acc is None else acc + img
        means.append(img.reshape(-1, 3).mean(axis=0))
        print(f"reference {case}: chunk {k + 1}/{chunks} ({time.perf_counter() - t0:.0f} s)",
              file=sys.stderr)
    image, chunk_means = acc / chunks, np.array(means)
    np.savez(path + ".tmp.npz", image=image, chunk_means=chunk_means)
    os.replace(path + ".tmp.npz", path)
    return image, chunk_means


def nimbus_render(exe, scene_path, case, spp, seed, sets, tmp):
    out = os.path.join(tmp, f"nimbus_{case}_{seed}.exr")
    # The PNG goes to the temporary folder too, not beside the scene.
    cmd = [exe, "render", scene_path, "--spp", str(spp), "--seed", str(seed), "-o", out,
           "--set", f"output.png={os.path.splitext(out)[0]}.png"]
    if case == "ss":
        cmd += ["--set", "render.max_volume_bounces=1"]
    for x in sets:
        cmd += ["--set", x]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"nimbus failed: {' '.join(cmd)}\n{p.stderr[-2000:]}")
    m = re.search(r"^\s*render\s+([0-9.]+) s", p.stdout + p.stderr, re.M)
    if not m:
        sys.exit(f"no `render N s` line in nimbus's summary:\n{(p.stdout + p.stderr)[-2000:]}")
    return float(m.group(1)), load_exr(out)


def mean_se(values):
    """Per-channel mean and standard error over independent renders (se None for one)."""
    import numpy as np
    v = np.array(values)
    m = v.mean(axis=0)
    se = v.std(axis=0, ddof=1) / math.sqrt(len(v)) if len(v) > 1 else None
    return m, se


def fmt_means(m, se):
    if se is None:
        return " ".join(f"{x:.5f}" for x in m)
    return " ".join(f"{x:.5f}±{e:.5f}" for x, e in zip(m, se))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    target = os.environ.get("CARGO_TARGET_DIR", "target")
    ap.add_argument("--nimbus", default=os.path.join(target, "release", "nimbus"))
    ap.add_argument("--scene", default="examples/dense_sphere.toml")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--cases", default="ms,ss")
    ap.add_argument("--seeds", type=int, default=1, help="independent renders per renderer (means ± se)")
    ap.add_argument("--ref-spp", type=int, default=2048)
    ap.add_argument("--cache", default=os.path.join(target, "peers", "dense_sphere"))
    ap.add_argument("--set", action="append", default=[], help="passed to nimbus render --set")
    ap.add_argument("--only", choices=["nimbus", "mitsuba"], default=None, help="render one side only")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    if a.ref_spp % CHUNK:
        sys.exit(f"--ref-spp must be a multiple of {CHUNK}")
    if os.path.exists(LLVM19):
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", LLVM19)
    import numpy as np
    s = dsm.load_nimbus_scene(a.scene)
    mask = ~dsm.light_mask(s)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        vol = dsm.write_vol(s, os.path.join(tmp, "density.vol"))
        for case in a.cases.split(","):
            if case not in ("ms", "ss"):
                sys.exit(f"unknown case {case!r} (ms or ss)")
            ref, chunk_means = reference(s, vol, case, a.ref_spp, a.cache)
            ref_mean, ref_se = mean_se(chunk_means)
            ref_med = ref[mask].mean(axis=0)
            rows.append({"case": case, "renderer": f"reference ({a.ref_spp} spp)", "spp": a.ref_spp,
                         "mean": ref_mean.tolist(), "mean_se": None if ref_se is None else ref_se.tolist(),
                         "medium_mean": ref_med.tolist()})
            for who in ("nimbus", "mitsuba"):
                if a.only and who != a.only:
                    continue
                times, imgs = [], []
                if who == "mitsuba":
                    scene = mitsuba_scene(s, vol, case, a.spp)
                    mitsuba_render(scene, 1, 999_999)  # warm-up: kernel compilation
                for seed in range(a.seeds):
                    if who == "nimbus":
                        t, img = nimbus_render(a.nimbus, a.scene, case, a.spp, seed + 1, a.set, tmp)
                    else:
                        t, img = mitsuba_render(scene, a.spp, seed)
                    times.append(t)
                    imgs.append(img)
                rmse = float(np.sqrt(np.mean((imgs[0] - ref) ** 2)))
                rmse_med = float(np.sqrt(np.mean((imgs[0][mask] - ref[mask]) ** 2)))
                m, se = mean_se([i.reshape(-1, 3).mean(axis=0) for i in imgs])
                med, med_se = mean_se([i[mask].mean(axis=0) for i in imgs])
                t = min(times)
                rows.append({"case": case, "renderer": who, "spp": a.spp, "time_s": round(t, 3),
                             "times_s": [round(x, 3) for x in times],
                             "rmse": rmse, "efficiency": 1.0 / (rmse * rmse * t),
                             "medium_rmse": rmse_med,
                             "medium_efficiency": 1.0 / (rmse_med * rmse_med * t),
                             "mean": m.tolist(), "mean_se": None if se is None else se.tolist(),
                             "medium_mean": med.tolist(),
                             "medium_se": None if med_se is None else med_se.tolist(),
                             "vs_ref_pct": (100 * (m / ref_mean - 1)).tolist(),
                             "medium_vs_ref_pct": (100 * (med / ref_med - 1)).tolist()})
    print(f"scene {a.scene}, {s['resolution'][0]}x{s['resolution'][1]}, seeds per renderer: {a.seeds}; "
          f"'medium' leaves out the {int((~mask).sum())} pixels that may see the light")
    print("| case | renderer | spp | time s | RMSE | mean R G B | vs ref % | 1/(RMSE^2 t) | Nimbus/Mitsuba |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "time_s" not in r:
            print(f"| {r['case']} | {r['renderer']} | {r['spp']} | | | "
                  f"{fmt_means(r['mean'], r['mean_se'])} | | | |")
            continue
        peer = [x for x in rows if x["case"] == r["case"] and x["renderer"] == "mitsuba"]
        mine = r["renderer"] == "nimbus" and peer
        r["ratio"] = r["efficiency"] / peer[0]["efficiency"] if mine else None
        r["medium_ratio"] = r["medium_efficiency"] / peer[0]["medium_efficiency"] if mine else None
        ratio = r["ratio"]
        print(f"| {r['case']} | {r['renderer']} | {r['spp']} | {r['time_s']:.2f} | {r['rmse']:.5f} | "
              f"{fmt_means(r['mean'], r['mean_se'])} | "
              f"{' '.join(f'{x:+.2f}' for x in r['vs_ref_pct'])} | {r['efficiency']:.1f} | "
              f"{'' if ratio is None else f'{ratio:.2f}'} |")
    print()
    print("Outside the light's own pixels ('medium'):")
    print("| case | renderer | RMSE | mean R G B | vs ref % | 1/(RMSE^2 t) | Nimbus/Mitsuba |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if "time_s" not in r:
            print(f"| {r['case']} | {r['renderer']} | | {fmt_means(r['medium_mean'], None)} | | | |")
            continue
        ratio = r["medium_ratio"]
        print(f"| {r['case']} | {r['renderer']} | {r['medium_rmse']:.5f} | "
              f"{fmt_means(r['medium_mean'], r['medium_se'])} | "
              f"{' '.join(f'{x:+.2f}' for x in r['medium_vs_ref_pct'])} | {r['medium_efficiency']:.0f} | "
              f"{'' if ratio is None else f'{ratio:.2f}'} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
