"""HUMANISE-format datasets on disk: the annotation CSV, our synthetic set, the real HUMANISE
release (SMPL-X pickles) and afford-motion's preprocessed 22-joint files.

Formats, as the public sources define them (checked 2024):
- HUMANISE's 2023 re-format (Silverster98/HUMANISE: dataset/dataset.md, dataset/re-format.py,
  visualize_demo.py): `annotation.csv` with exactly `ANNOTATION_FIELDS` (motion_id "%06d",
  scene_trans_* "%.8f", object_semantic_label the NYU40 id, action one of "sit", "stand up",
  "walk", "lie", text the utterance); `motions/<motion_id>.pkl`, a pickled tuple
  `(params (L, 159) float32, betas (10,))`, params = transl [0:3], global_orient [3:6] (axis
  angle), body_pose [6:69] (21 joints), hand_pose [69:159] (left 45, right 45, no PCA), for the
  neutral SMPL-X body at 30 fps, in the frame of the raw ScanNet scene translated by
  scene_trans (visualize_demo.py: `scene.apply_translation(scene_trans)`); object_id is the
  aggregation's objectId (dataset/align_motion.py), which is `Instance.id` in
  `scenes.scannet.load_scannet`. Train/test: ScanNet scene numbers below 600 train, the rest
  test (model/dataloader.py).
- afford-motion (afford-motion/afford-motion: prepare/datasets/HUMANISE/HUMANISE.py,
  prepare/smplx_to_vec.py): `annotations.csv` with the same columns less object_label, and
  `motions_pos/<motion_id>.npy`, float32 `(L, 66)`: the first 22 SMPL-X joints flattened, posed
  with betas set to zero, same frame. Plain .npy: read without unpickling.
- ours (`hsi.synth.dataset`): `annotation.csv` with `ANNOTATION_FIELDS`, `motions/<id>.npz` Motion
  NPZ (joints already in the scene frame; scene_trans is 0), scenes as ScanNet folders plus a
  `<scene_id>.meta.json` with the layout records, `splits/<split>.txt` scene lists.

Reading the release's pickles safely and turning SMPL-X parameters into joints is
`hsi.synth.smplx_io`'s part (its public names are re-exported here).
"""

from __future__ import annotations

import csv
import functools
import io
import json
import os
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hsi.synth.smplx_io import (
    DatasetError,
    SmplxParams,
    read_humanise_motion,
    smplx_joints,
    smplx_model_file,
    write_humanise_motion,
)
from msq.motion import Motion
from msq_hsi.atomic import atomic_path

ANNOTATION_FIELDS = ("motion_id", "scene_id", "scene_trans_x", "scene_trans_y", "scene_trans_z",
                     "object_id", "object_label", "object_semantic_label", "action", "text")
HUMANISE_FPS = 30.0
SPLITS = ("train", "val", "test")


# -- annotation.csv ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Annotation:
    """One row of annotation.csv. `object_label` is "" in afford-motion's file (no column)."""

    motion_id: str
    scene_id: str
    scene_trans: tuple[float, float, float]
    object_id: int
    object_label: str
    object_semantic_label: int
    action: str
    text: str

    @classmethod
    def from_row(cls, row: dict[str, Any]) -> Annotation:
        trans = row.get("scene_trans") or [row[f"scene_trans_{a}"] for a in "xyz"]
        return cls(str(row["motion_id"]), str(row["scene_id"]),
                   tuple(float(v) for v in trans), int(row["object_id"]),
                   str(row.get("object_label", "")), int(row["object_semantic_label"]),
                   str(row["action"]), str(row["text"]))

    def to_row(self) -> list[str]:
        return [self.motion_id, self.scene_id, *(f"{v:.8f}" for v in self.scene_trans),
                str(self.object_id), self.object_label, str(self.object_semantic_label),
                self.action, self.text]


def read_annotations(path: str | os.PathLike) -> list[Annotation]:
    """Rows of a HUMANISE (or afford-motion) annotation CSV; DatasetError names missing
    columns."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"annotation file not found: {path}")
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        need = set(ANNOTATION_FIELDS) - {"object_label"}
        if missing := sorted(need - set(reader.fieldnames or ())):
            raise DatasetError(f"{path}: missing column(s) {missing}; HUMANISE's annotation.csv "
                               f"has {', '.join(ANNOTATION_FIELDS)}")
        try:
            return [Annotation.from_row(r) for r in reader]
        except (TypeError, ValueError) as err:
            raise DatasetError(f"{path}: line {reader.line_num}: {err}") from None


def write_annotations(path: str | os.PathLike, rows: Sequence[Annotation]) -> Path:
    """annotation.csv as HUMANISE's re-format writes it (csv module defaults), atomically."""
    buf = io.StringIO(newline="")
    writer = csv.writer(buf)
    writer.writerow(ANNOTATION_FIELDS)
    writer.writerows(r.to_row() for r in rows)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.getvalue().encode("utf-8"))
    return Path(path)


# -- samples and scenes -----------------------------------------------------------------------
@dataclass
class Sample:
    """One sample: `motion` (joints `(T, 22, 3)` in the scene frame), the scene id, target
    instance id and label, action and text; `scene` loads the scene (cached by the dataset)."""

    motion: Motion
    annotation: Annotation
    split: str
    transform: np.ndarray | None = None
    _scene: Callable[[str], Any] | None = field(default=None, repr=False)

    scene_id = property(lambda self: self.annotation.scene_id)
    target_id = property(lambda self: self.annotation.object_id)
    target_label = property(lambda self: self.annotation.object_label)
    action = property(lambda self: self.annotation.action)
    text = property(lambda self: self.annotation.text)

    @property
    def scene(self) -> Any:
        if self._scene is None:
            raise DatasetError("this sample was made without a scene loader")
        return self._scene(self.scene_id)


def translate_scene(scene: Any, translation: Sequence[float]) -> Any:
    """A copy of `scene` moved by `translation` `(3,)` (instances, meta and name kept)."""
    from scenes.scene import Instance, Scene

    t = np.asarray(translation, np.float64)
    if not t.any():
        return scene
    mesh = scene.mesh.copy()
    mesh.apply_translation(t)
    inst = [Instance(i.id, i.label, i.nyu40, i.faces.copy()) for i in scene.instances]
    return Scene(mesh, inst, name=scene.name, meta=dict(scene.meta, translated_by=t.tolist()))


class _SceneCache:
    """The last `size` scenes loaded (loading a ScanNet folder is the slow part of a sample)."""

    def __init__(self, load: Callable[[str], Any], size: int = 8) -> None:
        self.load, self.size = load, max(1, size)
        self.items: OrderedDict[str, Any] = OrderedDict()

    def __call__(self, scene_id: str) -> Any:
        if scene_id in self.items:
            self.items.move_to_end(scene_id)
        else:
            self.items[scene_id] = self.load(scene_id)
            while len(self.items) > self.size:
                self.items.popitem(last=False)
        return self.items[scene_id]


def _scannet_folder(root: Path, scene_id: str) -> Path:
    for folder in (root / scene_id, root / "scans" / scene_id, root / "scenes" / scene_id):
        if folder.is_dir():
            return folder
    raise FileNotFoundError(f"ScanNet scene {scene_id} not found under {root} (looked in "
                            f"{scene_id}/, scans/{scene_id}/, scenes/{scene_id}/)")


def load_annotated_scene(root: str | os.PathLike, scene_id: str,
                         scene_trans: Sequence[float] = (0.0, 0.0, 0.0)) -> Any:
    """The ScanNet scene `scene_id` under `root` in a sample's frame: the raw files translated
    by `scene_trans` (HUMANISE's rule), with `<scene_id>.meta.json` merged into its meta."""
    from scenes.scannet import load_scannet

    folder = _scannet_folder(Path(root), scene_id)
    scene = load_scannet(folder, normalize=False)
    extra = folder / f"{scene_id}.meta.json"
    if extra.is_file():
        scene.meta = {**json.loads(extra.read_text()), **scene.meta}
    return translate_scene(scene, scene_trans)


class _Dataset(Sequence[Sample]):
    """Shared parts: annotations filtered to a split, a scene cache."""

    def __init__(self, annotations: list[Annotation], scene_root: Path, split: str,
                 scene_cache: int) -> None:
        self.annotations, self.split, self.scene_root = annotations, split, scene_root
        trans = {a.scene_id: a.scene_trans for a in annotations}
        self.scene = _SceneCache(
            lambda sid: load_annotated_scene(scene_root, sid, trans.get(sid, (0, 0, 0))),
            scene_cache)

    def __len__(self) -> int:
        return len(self.annotations)

    @property
    def scene_ids(self) -> list[str]:
        return sorted({a.scene_id for a in self.annotations})

    def __getitem__(self, index: int) -> Sample:  # type: ignore[override]
        if not -len(self) <= index < len(self):
            raise IndexError(f"sample {index} of {len(self)}")
        ann = self.annotations[index]
        motion, transform = self._motion(ann)
        return Sample(motion, ann, self.split, transform, self.scene)

    def _motion(self, ann: Annotation) -> tuple[Motion, np.ndarray | None]:
        raise NotImplementedError


class SynthDataset(_Dataset):
    """Our synthetic set (`hsi synth`): `split` "train", "val", "test" or "all"."""

    def __init__(self, root: str | os.PathLike, split: str = "train", *,
                 scene_cache: int = 8) -> None:
        self.root = Path(root)
        rows = read_annotations(self.root / "annotation.csv")
        if split != "all":
            if split not in SPLITS:
                raise DatasetError(f"split must be one of {SPLITS} or 'all', got {split!r}")
            listed = self.root / "splits" / f"{split}.txt"
            if not listed.is_file():
                raise FileNotFoundError(f"{listed}: no split list (not an `hsi synth` folder?)")
            keep = set(listed.read_text().split())
            rows = [r for r in rows if r.scene_id in keep]
        super().__init__(rows, self.root / "scenes", split, scene_cache)

    def _motion(self, ann: Annotation) -> tuple[Motion, np.ndarray | None]:
        path = self.root / "motions" / f"{ann.motion_id}.npz"
        motion = Motion.load(path)
        with np.load(path, allow_pickle=False) as data:
            transform = data["transform"] if "transform" in data.files else None
        return motion, transform


# -- the real HUMANISE release ----------------------------------------------------------------
class HumaniseDataset(_Dataset):
    """The real HUMANISE release: `root` holds annotation.csv and motions/*.pkl, `scannet_root`
    the ScanNet scans (`<root>/<scene_id>/` or `<root>/scans/<scene_id>/`). `split` "train"
    (ScanNet scenes < 600), "test" or "all". Reading a motion unpickles it: `allow_pickle=True`
    is required (module docstring); joints come from `smplx_joints` with `smplx_model_path`."""

    def __init__(self, root: str | os.PathLike, scannet_root: str | os.PathLike,
                 smplx_model_path: str | os.PathLike | None = None, *, split: str = "all",
                 allow_pickle: bool = False, gender: str = "neutral", zero_betas: bool = False,
                 scene_cache: int = 4) -> None:
        self.root = Path(root)
        rows = read_annotations(self.root / "annotation.csv")
        if split not in ("train", "test", "all"):
            raise DatasetError(f"HUMANISE splits are 'train', 'test' or 'all', got {split!r}")
        if split != "all":
            rows = [r for r in rows if (_scannet_number(r.scene_id) < 600) == (split == "train")]
        self.allow_pickle, self.model_path = allow_pickle, smplx_model_path
        self.gender, self.zero_betas = gender, zero_betas
        super().__init__(rows, Path(scannet_root), split, scene_cache)

    def params(self, index: int) -> SmplxParams:
        ann = self.annotations[index]
        return read_humanise_motion(self.root / "motions" / f"{ann.motion_id}.pkl",
                                    allow_pickle=self.allow_pickle)

    def _motion(self, ann: Annotation) -> tuple[Motion, np.ndarray | None]:
        params = read_humanise_motion(self.root / "motions" / f"{ann.motion_id}.pkl",
                                      allow_pickle=self.allow_pickle)
        joints = smplx_joints(params, self.model_path, gender=self.gender,
                              zero_betas=self.zero_betas)
        return Motion(joints, HUMANISE_FPS, ann.text, {"source": "HUMANISE",
                                                      "motion_id": ann.motion_id}), None


def _scannet_number(scene_id: str) -> int:
    try:
        return int(scene_id[5:9])  # "scene0123_00"
    except ValueError:
        raise DatasetError(f"not a ScanNet scene id: {scene_id!r}") from None


class AffordMotionDataset(_Dataset):
    """afford-motion's preprocessed HUMANISE: `root` holds annotations.csv (or annotation.csv)
    and motions_pos/<motion_id>.npy `(L, 66)`; no pickles, no SMPL-X needed."""

    def __init__(self, root: str | os.PathLike, scannet_root: str | os.PathLike, *,
                 split: str = "all", scene_cache: int = 4) -> None:
        self.root = Path(root)
        csv_path = next((p for p in (self.root / "annotations.csv", self.root / "annotation.csv")
                         if p.is_file()), self.root / "annotations.csv")
        rows = read_annotations(csv_path)
        if split != "all":
            rows = [r for r in rows if (_scannet_number(r.scene_id) < 600) == (split == "train")]
        super().__init__(rows, Path(scannet_root), split, scene_cache)

    def _motion(self, ann: Annotation) -> tuple[Motion, np.ndarray | None]:
        path = self.root / "motions_pos" / f"{int(ann.motion_id):06d}.npy"
        pos = np.load(path, allow_pickle=False)
        if pos.ndim != 2 or pos.shape[1] != 66:
            raise DatasetError(f"{path}: expected (L, 66) joint positions, got {pos.shape}")
        return Motion(pos.reshape(-1, 22, 3), HUMANISE_FPS, ann.text,
                      {"source": "afford-motion", "motion_id": ann.motion_id}), None


__all__ = ["ANNOTATION_FIELDS", "AffordMotionDataset", "Annotation", "DatasetError",
           "HumaniseDataset", "Sample", "SmplxParams", "SynthDataset", "load_annotated_scene",
           "read_annotations", "read_humanise_motion", "smplx_joints", "smplx_model_file",
           "translate_scene", "write_annotations", "write_humanise_motion"]


# -- which reader for a folder ------------------------------------------------------------------
FORMATS = ("synth", "afford_motion", "humanise")


def detect_format(root: str | os.PathLike, key: str = "data") -> str:
    """The format of the dataset folder `root` (its files decide, in the order of `FORMATS`),
    or an error saying what was looked for; `key` names the argument in the message."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{key}={root}: " + ("is a file; expected a dataset folder"
                                                     if root.exists() else "no such folder"))
    if (root / "manifest.json").is_file() and (root / "annotation.csv").is_file():
        return "synth"
    if (root / "motions_pos").is_dir() and any((root / n).is_file() for n in
                                               ("annotations.csv", "annotation.csv")):
        return "afford_motion"
    if (root / "annotation.csv").is_file() and (root / "motions").is_dir():
        return "humanise"
    raise DatasetError(
        f"{key}={root}: not a dataset folder this project reads; it knows {', '.join(FORMATS)}: "
        "synth (manifest.json + annotation.csv + motions/*.npz, from `hsi synth`), afford_motion "
        "(annotations.csv + motions_pos/*.npy) and humanise (annotation.csv + motions/*.pkl)")


def open_dataset(root: str | os.PathLike, fmt: str = "auto", split: str = "test", *,
                 scannet: str | None = None, smplx: str | None = None,
                 allow_pickle: bool = False, scene_cache: int = 4, key: str = "data") -> Any:
    """The reader of the dataset at `root`: `fmt` "auto" (`detect_format`), "synth"
    (`SynthDataset`; split train / val / test / all), "afford_motion" or "humanise" (the real
    sets: split train / test / all by ScanNet scene number; `scannet=` the ScanNet scans, and
    for the HUMANISE release the SMPL-X folder `smplx=` and `allow_pickle=true`)."""
    root = Path(root)
    fmt = detect_format(root, key) if fmt == "auto" else fmt
    if fmt not in FORMATS:
        raise DatasetError(f"format={fmt!r}: expected auto or one of {list(FORMATS)}")
    if fmt == "synth":
        return SynthDataset(root, split, scene_cache=scene_cache)
    if not scannet:
        raise DatasetError(f"{key}={root} is {fmt}: pass scannet=DIR, the ScanNet scans its "
                           "scenes come from")
    if fmt == "afford_motion":
        return AffordMotionDataset(root, scannet, split=split, scene_cache=scene_cache)
    return HumaniseDataset(root, scannet, smplx, split=split, allow_pickle=allow_pickle,
                           scene_cache=scene_cache)


@functools.lru_cache(maxsize=8)
def shared_dataset(root: str, fmt: str = "auto", split: str = "test", *,
                   scannet: str | None = None, smplx: str | None = None,
                   allow_pickle: bool = False, key: str = "data") -> Any:
    """`open_dataset`, opened once per process and arguments: the case runners and crop
    builders of one process (and its forked workers) share its readers and scene cache."""
    return open_dataset(root, fmt, split, scannet=scannet, smplx=smplx,
                        allow_pickle=allow_pickle, key=key)
