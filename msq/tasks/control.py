"""Pelvis trajectory control (`msq control`; the paper's Sec. 4.2).

The asked trajectory `(T, 3)` (pelvis positions, metres, z-up, at the tokenizer's 20 fps) is
written into h3d263 features: the pelvis channels (root angular velocity 0, root xz velocity,
root height, the pelvis' own local velocity) come from the trajectory and every other channel is
its dataset mean (zero in the normalised space), as are all channels of padding frames when
`length` > T. Scale-1 tokens for them (the pelvis scale, whose encoder reads only pelvis
channels) are FIXED and every other scale is generated. Which scale-1 tokens
(`pelvis_tokens=`): "fit" (default) fits them to the asked path through the decoder
(`msq.tasks.token_fit`: a path on the mean pose is nothing the encoder was trained on, and its
ids decode to a path tens of centimetres off); "encode" takes the encoder's ids.

Alignment: h3d263 motions start at the origin facing +y (z-up world). The asked trajectory is
moved the same way: translated so its first point's xy is the origin (its height is kept: z is
the pelvis height above the floor), and turned about z so its initial direction of travel (the
first point more than `HEADING_MIN_M` away horizontally) is +y; a trajectory that never moves
that far keeps its heading.

Heading (`heading=`): "travel" (default) turns the root to face the direction of travel
(horizontal velocity, held while the pelvis moves slower than `HEADING_MIN_SPEED_MS`, smoothed
over `HEADING_SMOOTH_FRAMES`), the way people walk, so the fixed pelvis tokens describe a motion
like those the tokenizer was trained on; "none" keeps root rotation 0 throughout (a body that
slides sideways round a curve) and leaves where it faces to the other scales; an array `(T,)`
of yaw angles (radians about +z, 0 facing +y, counter-clockwise: the scene convention) asks for
that facing at every frame (a planner that turns the body to sit down, backwards, on a seat).
With an explicit heading the canonical frame turns the first asked yaw onto +y.

Batches and the redraw seat (`control_batch`): `num` samples of the same trajectory and text
are drawn together (one seed, different draws per row). `redraw_frames` is a `FrameHook`: it
sees the finished motions (in the asked frame, as they would be returned) and may flag frames to
draw again; the tokens of scales 2.. over those frames (one token of margin) are re-masked and
sampled again with everything else fixed (`msq.sampling`'s redraw seat), `redraw_rounds` times
at most.

Root (`root=`): the decoder reads all scales, and the generated scales 2-6 move the decoded root
too, so the pelvis drifts from the fixed scale-1 tokens (measured figures: README,
"Evaluation", trajectory control). "tokens" takes the yaw and ground velocity from the fixed
pelvis tokens decoded alone (MSQ(1, 1): the scale that owns the pelvis) and carries the
generated pose along them, the tokens' own path with nothing written back. "trajectory"
(default) writes the asked heading and horizontal
velocity back into the decoded features before the joints are recovered: the pelvis then
follows the trajectory's ground path exactly and the generated body (pose and height: h3d263
stores every joint's height absolutely, so the pelvis height alone cannot be moved without
stretching the body) is carried along it; "generated" keeps the decoded root. Every error is
in the motion's meta (`pelvis_error_cm` of the output, `tokens_pelvis_error_cm`,
`generated_pelvis_error_cm`, and `pelvis_fit_cm`: MSQ(1, 1)'s path error before and after
fitting). The generated motion is put back into the asked frame by the inverse
transform and the pelvis error is measured there, over the T asked frames.

The foot fit (`foot_fit_iters=`, default `FOOT_FIT_ITERS`; 0 = the tokens as sampled): after
sampling, the ids of every generated scale (2..) are fitted through the decoder so that the
root all scales decode to follows the asked path, planted feet stay still and the pose stays
near what was sampled (`msq.tasks.foot_fit`; the figures in `meta["foot_fit"]`). It runs
after the redraw seat's last round: the frame hook sees the motions as sampled.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from msq.axes import zup_to_yup
from msq.motion import Motion
from msq.representation.h3d263 import root_channels
from msq.rotation import qrot, qyaw, rotate_z, wrap_angle
from msq.sampling import sample
from msq.task_configs import (
    CONTROL_FIT_ITERS,
    FOOT_FIT_ITERS,
    HEADINGS,
    PELVIS_TOKENS,
    ROOTS,
    check_fit,
)
from msq.tasks.common import (
    FrameHook,
    TaskError,
    check_bundle,
    check_frames,
    decode_features,
    encode_ids,
    frame_redraw,
    ids_lists,
    text_condition,
    text_or_empty,
    token_counts,
)
from msq.tasks.foot_fit import fit_feet_batch
from msq.tasks.token_fit import fit_pelvis_ids, root_path

if TYPE_CHECKING:
    from msq.transformer import Condition
    from msq.transformer_io import Generator

HEADING_MIN_M = 0.05     # travel (m) that defines the trajectory's initial heading
HEADING_MIN_SPEED_MS = 0.3   # slower than this the facing direction is held, not re-estimated
HEADING_SMOOTH_FRAMES = 5    # moving-average window of the unwrapped facing angle
MAX_SPEED_MS = 4.0       # sustained pelvis speed a person can be asked for (a run; walks 1-2)
SPEED_WINDOW_S = 0.25    # the sustained speed is the mean over this window
MAX_STEP_MS = 10.0       # one frame step faster than this is a jump in the path, not motion
UNITS_SPEED_MS = 50.0    # beyond this (or the span) the units are probably not metres
MAX_SPAN_M = 100.0       # larger than any capture volume
PELVIS_Z_M = (0.05, 2.5)  # the pelvis' median height above the floor, lying to on a tall seat


def check_trajectory(traj: Any, fps: float, where: str = "trajectory") -> np.ndarray:
    """`(T, 3)` pelvis positions in metres -> float64 array, or TaskError saying what is wrong
    (shape, NaN/inf, units that look like cm or mm)."""
    arr = np.asarray(traj)
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.issubdtype(arr.dtype, np.number):
        raise TaskError(f"{where}: expected a numeric (T, 3) array of pelvis positions (metres, "
                        f"z-up), got shape {arr.shape} dtype {arr.dtype}")
    if len(arr) < 2:
        raise TaskError(f"{where}: expected at least 2 frames, got {len(arr)}")
    if not np.isfinite(arr).all():
        bad = int(np.argwhere(~np.isfinite(arr).all(1))[0, 0])
        raise TaskError(f"{where}: NaN or inf at frame {bad}")
    arr = arr.astype(np.float64)
    step = np.linalg.norm(np.diff(arr, axis=0), axis=1)                      # (T-1,) m
    speed = float(step.max() * fps)
    span = float((arr.max(0) - arr.min(0)).max())
    if speed > UNITS_SPEED_MS or span > MAX_SPAN_M:
        raise TaskError(f"{where}: peak speed {speed:.1f} m/s and span {span:.1f} m at {fps:g} "
                        f"fps are not human (limits {MAX_SPEED_MS:g} m/s, {MAX_SPAN_M:g} m): the "
                        "positions are probably in cm or mm; give metres")
    z = float(np.median(arr[:, 2]))
    if not PELVIS_Z_M[0] <= z <= PELVIS_Z_M[1]:
        raise TaskError(f"{where}: the pelvis is at a median height of {z:.2f} m; expected "
                        f"{PELVIS_Z_M[0]:g}-{PELVIS_Z_M[1]:g} m above the floor (about 0.9 m "
                        "standing): positions are metres, z-up, the pelvis, not its ground path")
    if speed > MAX_STEP_MS:
        i = int(step.argmax())
        raise TaskError(f"{where}: the path jumps {step[i]:.2f} m between frames {i} and {i + 1} "
                        f"({speed:.1f} m/s at {fps:g} fps): a teleport no body can follow; "
                        "give a continuous path")
    width = max(1, int(round(SPEED_WINDOW_S * fps)))
    sustained = np.convolve(step, np.ones(width) / width, mode="valid") * fps
    if sustained.max() > MAX_SPEED_MS:
        i = int(sustained.argmax())
        raise TaskError(f"{where}: asks for {sustained[i]:.1f} m/s over frames {i}-{i + width} "
                        f"(from {i / fps:.2f} s at {fps:g} fps); people walk at 1-2 m/s and run "
                        f"at up to about {MAX_SPEED_MS:g} m/s: slow the path down or lengthen it")
    return arr


def check_heading(heading: Any, frames: int) -> str | np.ndarray:
    """"travel", "none", or yaw angles `(T,)` (radians, finite) for the T trajectory frames."""
    if isinstance(heading, str):
        if heading not in HEADINGS:
            raise TaskError(f"heading={heading!r}: expected one of {list(HEADINGS)} or an array "
                            "of yaw angles")
        return heading
    arr = np.asarray(heading, dtype=np.float64)
    if arr.shape != (frames,) or not np.isfinite(arr).all():
        raise TaskError(f"heading: expected {frames} finite yaw angles (radians, one per "
                        f"trajectory frame), got shape {arr.shape}")
    return arr


def canonical_transform(traj: np.ndarray, heading: str | np.ndarray = "travel"
                        ) -> tuple[np.ndarray, float]:
    """`(T, 3)` z-up trajectory -> (xy origin (3,), yaw angle) such that
    `rotate_z(traj - origin, yaw)` starts at the origin heading +y (with explicit yaw angles:
    facing +y)."""
    origin = np.array([traj[0, 0], traj[0, 1], 0.0])
    if not isinstance(heading, str):
        return origin, float(-heading[0])
    d = traj[:, :2] - traj[0, :2]
    far = np.flatnonzero(np.linalg.norm(d, axis=1) > HEADING_MIN_M)
    if not len(far):
        return origin, 0.0
    dx, dy = d[far[0]]
    return origin, float(np.pi / 2 - np.arctan2(dy, dx))


def travel_facing(p_yup: np.ndarray, fps: float) -> np.ndarray:
    """Canonical y-up pelvis points `(N, 3)` -> facing quaternions `(N, 4)` (world -> facing, as
    h3d263's `facing_quat`) that turn +z onto the direction of travel. Frame 0 faces +z (the
    canonical start); while the pelvis is slower than HEADING_MIN_SPEED_MS the last direction
    is held."""
    step = np.diff(p_yup[:, [0, 2]], axis=0)                         # (N-1, 2) x, z
    moving = np.linalg.norm(step, axis=1) * fps > HEADING_MIN_SPEED_MS
    direction = np.arctan2(step[:, 0], step[:, 1])                    # from +z towards +x
    full, cur = np.zeros(len(p_yup)), 0.0
    for i in range(len(step)):
        if moving[i]:  # the equivalent of the new direction nearest the current one (unwrap)
            cur += wrap_angle(direction[i] - cur)
        full[i + 1] = cur
    k = min(HEADING_SMOOTH_FRAMES, len(full))
    if k > 1:
        padded = np.concatenate([np.full(k // 2, full[0]), full, np.full(k - 1 - k // 2,
                                                                         full[-1])])
        full = np.convolve(padded, np.ones(k) / k, mode="valid")
    full[0] = 0.0  # h3d263 decodes every motion as starting with zero heading
    return qyaw(-full)


def given_facing(yaw_canon: np.ndarray) -> np.ndarray:
    """Canonical yaw angles `(T,)` (z-up, 0 = +y) -> facing quaternions `(T + 1, 4)` as
    `travel_facing` gives them (the extra last frame holds the last yaw). The z-up yaw equals
    the y-up angle from +z towards +x that `travel_facing` measures (x_yup = -x_zup,
    z_yup = y_zup), so only the unwrapping and the zero start are needed."""
    full = np.unwrap(np.concatenate([yaw_canon, yaw_canon[-1:]]))
    return qyaw(-(full - full[0]))


def trajectory_features(traj_canon: np.ndarray, mean: np.ndarray, frames: int,
                        heading: str | np.ndarray = "travel", fps: float = 20.0) -> np.ndarray:
    """Canonical z-up pelvis trajectory `(T, 3)` -> raw h3d263 features `(frames, 263)`: pelvis
    channels from the trajectory on the first T frames (the root turned as `heading` says, see
    the module doc), the mean everywhere else. The channels follow h3d263's own formulas
    (`features_from_positions`), so decoding gives the trajectory back."""
    heading = check_heading(heading, len(traj_canon))
    t = len(traj_canon)
    p = zup_to_yup(traj_canon)
    p = np.concatenate([p, p[-1:] + (p[-1:] - p[-2:-1])])   # one more point for the last velocity
    vel = np.diff(p, axis=0)                                  # (T, 3) y-up world
    if isinstance(heading, str):
        rot = travel_facing(p, fps) if heading == "travel" else qyaw(np.zeros(len(p)))
    else:
        rot = given_facing(heading)
    feats = np.tile(np.asarray(mean, dtype=np.float64), (frames, 1))
    feats[:t, 0:4] = root_channels(p, rot)
    feats[:t, 193:196] = qrot(rot[:-1], vel)
    return feats.astype(np.float32)


def control_batch(gen: Generator, trajectory: Any, text: str | None = None, *, num: int = 1,
                  length: int | None = None, steps: int = 5, temperature: float = 1.0,
                  top_k: int | None = None, cfg_scale: float = 1.0, seed: int | None = 0,
                  precision: str = "fp32", heading: Any = "travel", root: str = "trajectory",
                  redraw_frames: FrameHook | None = None, redraw_rounds: int = 1,
                  condition: Condition | None = None, pelvis_tokens: str = "fit",
                  fit_iters: int = CONTROL_FIT_ITERS, foot_fit_iters: int = FOOT_FIT_ITERS
                  ) -> list[Motion]:
    """`num` motions whose pelvis follows `trajectory` `(T, 3)` (metres, z-up, tokenizer fps),
    in the asked frame; each motion's meta has `pelvis_error_cm` (mean over the T asked
    frames), `tokens_pelvis_error_cm` (the tokens alone: the root the fixed pelvis tokens
    decode to, under the generated pose) and `generated_pelvis_error_cm` (the root all scales
    decode to). `length` frames >= T (None = T). See the module doc for the alignment,
    `heading`, `root`, `pelvis_tokens`, `foot_fit_iters` and the redraw seat. `condition`:
    extra condition inputs for `num` samples beside the text (scene tokens, in the canonical
    frame `canonical_transform(trajectory, heading)` gives)."""
    check_bundle(gen)
    if root not in ROOTS:
        raise TaskError(f"root={root!r}: expected one of {list(ROOTS)}")
    if pelvis_tokens not in PELVIS_TOKENS:
        raise TaskError(f"pelvis_tokens={pelvis_tokens!r}: expected one of {list(PELVIS_TOKENS)}")
    try:
        check_fit(fit_iters)
        check_fit(foot_fit_iters, name="foot_fit_iters")
    except ValueError as err:
        raise TaskError(str(err)) from None
    if gen.tokenizer.config.representation != "h3d263":
        raise TaskError("trajectory control needs an h3d263 tokenizer, got "
                        f"{gen.tokenizer.config.representation!r}")
    if int(num) < 1:
        raise TaskError(f"num={num}: expected at least one sample")
    traj = check_trajectory(trajectory, gen.tokenizer.fps)
    t = len(traj)
    heading = check_heading(heading, t)
    frames = check_frames(gen, t if length is None else length, "trajectory length" if
                          length is None else "length")
    if frames < t:
        raise TaskError(f"length={frames} is shorter than the trajectory ({t} frames)")
    origin, yaw = canonical_transform(traj, heading)
    canon = rotate_z(traj - origin, yaw)
    if not isinstance(heading, str):
        heading = heading + yaw
    feats = trajectory_features(canon, gen.tokenizer.feature_mean.cpu().numpy(), frames, heading,
                                gen.tokenizer.fps)
    fit = None
    if pelvis_tokens == "fit":
        fit = fit_pelvis_ids(gen.tokenizer, feats, root_path(torch.from_numpy(feats[:t])),
                             iters=int(fit_iters))
        encoded = fit.encoded
        encoded[0] = fit.ids[None].to(encoded[0].dtype)
    else:
        encoded = encode_ids(gen, feats)
    traj_ids = [i.expand(int(num), -1).clone() for i in encoded]
    text = text_or_empty(text)
    cond = text_condition(gen, [text] * int(num))[0] if text is not None else None
    if condition is not None:
        from msq.tasks.generate import with_condition

        cond = with_condition(cond, condition) if cond is not None else condition
    fixed_mask = [torch.zeros_like(i, dtype=torch.bool) for i in traj_ids]
    fixed_mask[0] = traj_ids[0] >= 0
    counts = token_counts(gen, [frames] * int(num))
    rep = gen.tokenizer.representation
    ground = list(rep.integrated_channels)

    # the root MSQ(1, 1) decodes the fixed pelvis tokens to: the same for every sample
    pelvis_root = gen.tokenizer.decode([i[:1].to(gen.tokenizer.mean.device) for i in traj_ids],
                                       scales=[0], lengths=[frames])[0, :, ground].cpu().numpy()

    def placed(f: np.ndarray) -> tuple[np.ndarray, float]:
        joints = rotate_z(rep.decode(f), -yaw) + origin
        return joints, float(np.linalg.norm(joints[:t, 0] - traj, axis=1).mean() * 100.0)

    def finish(ids: list[torch.Tensor]) -> list[tuple[np.ndarray, float, float, float]]:
        """ids -> per sample (joints in the asked frame, error cm, all-scales error cm,
        pelvis-tokens error cm)."""
        out = []
        for f in decode_features(gen, [i.cpu() for i in ids], [frames] * len(ids[0])):
            f = f.numpy()
            joints, generated = placed(f)
            # the channels decode integrates (yaw and xz velocity), not the height (channel
            # 3): h3d263 stores the other joints' heights absolutely, so a new pelvis height
            # alone would stretch the body
            g = f.copy()
            g[:, ground] = pelvis_root
            by_tokens, tokens_err = placed(g)
            err = generated
            if root == "tokens":  # the root the pelvis tokens own, the pose of all scales
                joints, err = by_tokens, tokens_err
            elif root == "trajectory":  # the asked heading and ground path, the generated pose
                f[:t, ground] = feats[:t, ground]
                joints, err = placed(f)
            out.append((joints.astype(np.float32), err, generated, tokens_err))
        return out

    hook = None
    if redraw_frames is not None:
        def as_motions(ids: list[torch.Tensor]) -> list[Motion]:
            return [Motion(joints=j, fps=gen.tokenizer.fps, text=text or "")
                    for j, *_ in finish(ids)]

        hook = frame_redraw(redraw_frames, as_motions, counts, frames, keep_scales=(0,))
    ids = sample(gen.transformer, cond, counts, steps, temperature=temperature, top_k=top_k,
                 cfg_scale=cfg_scale, seed=seed, fixed_ids=traj_ids, fixed_mask=fixed_mask,
                 precision=precision, redraw=hook, redraw_rounds=redraw_rounds)
    ids = [i.cpu() for i in ids]
    fitted = None
    if foot_fit_iters:  # every generated scale fitted to the path, planted feet still
        ids, fitted = fit_feet_batch(gen.tokenizer, ids, [frames] * int(num),
                                     goal=root_path(torch.from_numpy(feats[:t])),
                                     fixed_scales=(0,), iters=int(foot_fit_iters))
    meta = {"task": "control", "trajectory_frames": t, "yaw": yaw, "origin": origin.tolist(),
            "steps": steps, "seed": seed, "cfg_scale": cfg_scale, "precision": precision,
            "heading": heading if isinstance(heading, str) else "given", "root": root,
            "scale1_ids": traj_ids[0][0].tolist(), "pelvis_tokens": pelvis_tokens}
    if fit is not None:
        meta["pelvis_fit_cm"] = [fit.encoded_error_m * 100.0, fit.fitted_error_m * 100.0]
    return [Motion(joints=joints, fps=gen.tokenizer.fps, text=text or "",
                   meta=dict(meta, pelvis_error_cm=err, generated_pelvis_error_cm=generated,
                             tokens_pelvis_error_cm=tokens_err, sample=b,
                             ids=ids_lists(ids, b), foot_fit=None if fitted is None else
                             fitted[b].meta(int(foot_fit_iters))))
            for b, (joints, err, generated, tokens_err) in enumerate(finish(ids))]


def control(gen: Generator, trajectory: Any, text: str | None = None, *,
            length: int | None = None, steps: int = 5, temperature: float = 1.0,
            top_k: int | None = None, cfg_scale: float = 1.0, seed: int | None = 0,
            precision: str = "fp32", heading: Any = "travel", root: str = "trajectory",
            pelvis_tokens: str = "fit", fit_iters: int = CONTROL_FIT_ITERS,
            foot_fit_iters: int = FOOT_FIT_ITERS) -> tuple[Motion, float]:
    """One motion whose pelvis follows `trajectory` (`control_batch` with num=1): returns
    (Motion in the asked frame, mean pelvis error in cm over the T asked frames)."""
    motion = control_batch(gen, trajectory, text, num=1, length=length, steps=steps,
                           temperature=temperature, top_k=top_k, cfg_scale=cfg_scale,
                           seed=seed, precision=precision, heading=heading, root=root,
                           pelvis_tokens=pelvis_tokens, fit_iters=fit_iters,
                           foot_fit_iters=foot_fit_iters)[0]
    return motion, float(motion.meta["pelvis_error_cm"])
