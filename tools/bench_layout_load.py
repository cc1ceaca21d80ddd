"""Load time and peak memory of layouts of five real furniture models (`scenes.layout.load_layout`
with `units` / `up` "auto", sit / lie supports estimated at the placed size). Prints a markdown
table (tools/benchlib.print_table).

    .venv/bin/python tools/bench_layout_load.py [--repeats 3]

Layouts (each load runs in a fresh child process, so file caches in Python, the model caches
and the peak resident memory are its own):
1. "shipped OBJ": tests/data/blendswap_cc0 as it comes (couch, chair2, bed3, table,
   bedsideTable2: Blend Swap OBJ, centimetres, y-up).
2. "shipped OBJ, scale 0.01": the same with `"scale": 0.01` (centimetre models scaled to metres
   by hand instead of `units`), where a support grid over the unscaled footprint would cast
   far too many rays (column "rays before").
3. "mixed formats": the shipped models converted in a temporary folder to what users also have:
   the bed as PLY in metres z-up, the table as STL in millimetres z-up, the nightstand as GLB.
4. "sweethome3d": when Debian's sweethome3d-furniture is installed, five big models of its
   BlendSwap-CC-0 library extracted as they come: bed3 (35.7k faces), bed1 (45.2k), oakChair
   (31.8k), L_shaped_sofa (58.0k), winchesterSofa (23.3k).

Columns: faces of the five models; load time (best of `--repeats` children); peak RSS of the
child (`resource.getrusage(RUSAGE_SELF).ru_maxrss`) and its growth over the RSS after the
imports; the Python heap peak during the load (tracemalloc, a separate child: tracing slows the
load); rays cast (supports and the up-axis test, counted at trimesh's embree intersector);
"rays before", the rays an unbounded 2 cm support grid over the unscaled footprint would cast.
Measured figures: README, "Loading real furniture meshes".
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
import warnings
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchlib import print_table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "tests" / "data" / "blendswap_cc0"
MODELS = ("couch", "chair2", "bed3", "table", "bedsideTable2")
SH3D_MODELS = ("bed3", "bed1", "oakChair", "L_shaped_sofa", "winchesterSofa")
LABELS = {"couch": "couch", "chair2": "chair", "bed3": "bed", "table": "table",
          "bedsideTable2": "bedside table", "bed1": "bed", "oakChair": "chair",
          "L_shaped_sofa": "sofa", "winchesterSofa": "sofa"}
# the previous main's _SIT_BAND keys: the labels whose supports it estimated
OLD_SIT_LABELS = ("chair", "armchair", "sofa", "stool", "bench", "toilet", "bed")


def _room(folder: Path, files: list[tuple[str, str]], scale: float | None = None) -> Path:
    """A layout JSON in `folder` placing (label, file) pairs 3 m apart in a 16 x 4 m room."""
    objects = []
    for k, (label, file) in enumerate(files):
        obj = {"label": label, "file": file, "position": [-6.0 + 3.0 * k, 0.0]}
        if scale is not None:
            obj["scale"] = scale
        objects.append(obj)
    path = folder / f"room_{len(list(folder.glob('room_*.json')))}.json"
    path.write_text(json.dumps({"room": {"width": 16.0, "depth": 4.0}, "objects": objects}))
    return path


def _mixed(folder: Path) -> Path:
    """The shipped models with three of them converted to PLY (m, z-up), STL (mm, z-up), GLB."""
    import trimesh

    from scenes.mesh_io import Y_UP_TO_Z_UP, join_parts, mesh_parts

    rot = Y_UP_TO_Z_UP[:3, :3].T
    out = {"bed3": ("bed.ply", lambda v: v @ rot * 0.01), "table": ("table.stl",
                                                                     lambda v: v @ rot * 10.0),
           "bedsideTable2": ("nightstand.glb", lambda v: v * 0.01)}
    files = []
    for name in MODELS:
        source = SHIPPED / name / f"{name}.obj"
        if name not in out:
            files.append((LABELS[name], str(source)))
            continue
        target, convert = out[name]
        v, f, _ = join_parts(mesh_parts(trimesh.load_scene(str(source), process=False))[0])
        mesh = trimesh.Trimesh(convert(v), f, process=False)
        (folder / target).write_bytes(mesh.export(file_type=target.rsplit(".", 1)[1]))
        files.append((LABELS[name], target))
    return _room(folder, files)


def _sh3d(folder: Path) -> Path | None:
    """Five big models of the installed BlendSwap-CC-0 library, extracted unchanged."""
    from scenes import models

    if not models.sweethome3d_available():
        return None
    lib = next(iter(models.SH3D_DIR.glob("BlendSwap-CC-0.sh3f")), None)
    if lib is None:
        return None
    with zipfile.ZipFile(lib) as zf:
        for n in zf.namelist():
            if any(n.startswith(f"blendswap-cc-0/{m}/") for m in SH3D_MODELS):
                zf.extract(n, folder / "sh3d")
    return _room(folder, [(LABELS[m], str(folder / "sh3d" / "blendswap-cc-0" / m / f"{m}.obj"))
                          for m in SH3D_MODELS])


def _old_rays(path: Path) -> int:
    """Rays of the previous main's support grid: 2 cm steps over the footprint of the mesh as
    the file has it (no unit applied: a centimetre couch was 207 m long there), for the labels
    its sit / lie table knew."""
    import numpy as np
    import trimesh

    from scenes.mesh_frame import resolve_frame
    from scenes.mesh_io import join_parts, mesh_parts

    total = 0
    for obj in json.loads(path.read_text())["objects"]:
        if obj["label"].lower() not in OLD_SIT_LABELS:
            continue
        file = Path(obj["file"]) if Path(obj["file"]).is_absolute() else path.parent / obj["file"]
        v, f, _ = join_parts(mesh_parts(trimesh.load_scene(str(file), process=False))[0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            up = resolve_frame(v, f, file, label=obj["label"]).up
        ext = np.ptp(v, axis=0)
        w, d = (ext[0], ext[2]) if up == "y" else (ext[0], ext[1])
        total += len(np.arange(0.01, w, 0.02)) * len(np.arange(0.01, d, 0.02))
    return total


def child(path: str, trace: bool) -> None:
    """Load one layout; print JSON figures (seconds, RSS, tracemalloc peak, rays, faces)."""
    import trimesh.ray.ray_pyembree as embree

    from scenes.layout import load_layout

    rays = [0]
    original = embree.RayMeshIntersector.intersects_location

    def counting(self, origins, *args, **kwargs):  # type: ignore[no-untyped-def]
        rays[0] += len(origins)
        return original(self, origins, *args, **kwargs)

    embree.RayMeshIntersector.intersects_location = counting  # type: ignore[method-assign]
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_layout(path)
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] if trace else 0
    objects = scene.meta["objects"]
    print(json.dumps({
        "seconds": seconds, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "base_mb": base / 1024, "trace_mb": peak / 2**20, "rays": rays[0],
        "faces": int(sum(len(scene.instance(int(k)).faces) for k in objects)),
        "supports": [[objects[k]["label"], [s["action"] for s in objects[k]["supports"]]]
                     for k in objects]}))


def _run(path: Path, trace: bool) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", str(path)]
                         + (["--trace"] if trace else []), capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.child, args.trace)
        return
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shipped = [(LABELS[m], str(SHIPPED / m / f"{m}.obj")) for m in MODELS]
        cases = [("shipped OBJ", _room(folder, shipped)),
                 ("shipped OBJ, scale 0.01", _room(folder, shipped, 0.01)),
                 ("mixed formats (OBJ cm, PLY m, STL mm, GLB)", _mixed(folder))]
        big = _sh3d(folder)
        if big is not None:
            cases.append(("sweethome3d BlendSwap-CC-0 (bed3, bed1, oakChair, L sofa, sofa)",
                          big))
        rows = []
        for name, path in cases:
            runs = [_run(path, trace=False) for _ in range(args.repeats)]
            traced = _run(path, trace=True)
            best = min(runs, key=lambda r: r["seconds"])
            rss = max(r["rss_mb"] for r in runs)
            rows.append([name, f"{best['faces']:,}", f"{best['seconds']:.2f}", f"{rss:.0f}",
                         f"{rss - best['base_mb']:.0f}", f"{traced['trace_mb']:.0f}",
                         f"{best['rays']:,}", f"{_old_rays(path):,}",
                         "; ".join(f"{k}: {'+'.join(v) or '-'}" for k, v in best["supports"])])
    print_table("Layout load: five real furniture models, units/up auto",
                ["layout", "faces", "load s", "peak RSS MB", "RSS growth MB",
                 "tracemalloc peak MB", "rays cast", "rays before", "supports"], rows)


if __name__ == "__main__":
    main()
