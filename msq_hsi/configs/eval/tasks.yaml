# @package _global_
# msq evaluate-tasks (= python tools/eval_motion_tasks.py; typed by msq.eval.tasks.TasksEvalConfig)
#   msq evaluate-tasks checkpoint=checkpoints/msq-t2m edit_checkpoint=checkpoints/msq-edit \
#       out=outputs/eval/motion_tasks threads=1
# Writes OUT.json (every figure, the command, machine, checkpoints, wall time per section) and
# OUT.md (one table per task), atomically, after each section. A finished section is reused on a
# re-run with the same settings unless force=true.
#
# Budget: the defaults are sized for about 15 minutes on 1 CPU thread. Measured with the
# shipped bundles (checkpoints/msq-t2m, width 128, depth 4; AMD EPYC, 1 thread) on all 450
# held-out windows and 200 triplets: t2m 177 s, control 63 s, inpainting 319 s (5 modes),
# editing 11 s (K=1): 570 s in all. That was before the tasks fitted their tokens
# (msq.tasks.token_fit): the pelvis fit adds 0.22 s per 196-frame control window and the kept-part
# fit 0.77 s per 196-frame inpainting window and mode (medians, 2 idle threads) (2026-12-25: control 505 s
# beside other runs; inpainting, see docs/motion_tasks.md). control_fit_iters=0 /
# inpaint_fit_iters=0 give the old timing (and the tokens as encoded / sampled).
# To get there, two things are below the HumanML3D protocol and the table's header says so:
#   runs 2 generation repeats for the t2m CI (HumanML3D: 20); control / inpainting / editing
#   run once (task_runs 1: the CI is then over R-precision shuffles);
#   MultiModality on 20 texts x 6 generations (HumanML3D: 10 pairs drawn from 20).
# Fuller: runs=3 task_runs=3 mm_gens=10 (about 2.5x longer); faster: task_limit=128.
checkpoint: checkpoints/msq-t2m        # t2m generator bundle (msq.transformer_io)
edit_checkpoint: checkpoints/msq-edit  # edit bundle; null = the editing rows say "not run"
evaluator: checkpoints/msq-eval        # text-motion evaluator (python -m msq.eval.train_evaluator)
heldout: outputs/captions/heldout      # held-out Motion NPZ; `text` = captions, first canonical
edits_heldout: outputs/edits/heldout   # held-out edit triplets (source_joints, target_joints)
sections: [t2m, control, inpaint, edit]  # sections to run: a subset of t2m, control, inpaint, edit
limit: null                 # held-out windows for t2m (null = all, 450)
task_limit: null            # held-out windows for control and inpainting (null = limit)
edit_limit: null            # edit triplets (null = all, 200)
repeats: 20                 # R-precision / Diversity / retrieval shuffles per run (HumanML3D: 20)
runs: 2                     # t2m generation repeats (seeds seed, seed+1, ...); CI over runs
task_runs: 1                # repeats of control / inpainting / editing; 1 = CI over shuffles
mm_texts: 20                # MultiModality: texts ...
mm_gens: 6                  # ... x generations each (HumanML3D: 10 pairs drawn from 20)
batch: 32                   # t2m generation batch
steps: 5                    # K sampling iterations (t2m, control, inpainting)
cfg_scale: 4.0              # classifier-free guidance (1 = none)
temperature: 1.0            # sampling temperature (>= 0; 0 = greedy)
precision: fp32             # fp32 | bf16 (msq.sampling.PRECISIONS)
control_heading: travel     # msq.tasks.control heading= (travel | none)
control_root: trajectory    # msq.tasks.control root= (trajectory | tokens | generated)
control_pelvis_tokens: fit  # msq.tasks.control pelvis_tokens= (fit | encode)
control_fit_iters: 40       # msq.tasks.control fit_iters=
control_foot_fit_iters: 60  # msq.tasks.control foot_fit_iters= (msq.tasks.foot_fit; 0 = the tokens as sampled)
t2m_foot_fit_iters: 0       # the foot fit of the t2m outputs (msq generate foot_fit_iters=); 0 = as sampled
inpaint_fit_iters: 100      # msq.tasks.inpaint fit_iters= (0 = the sampled tokens as they are)
inpaint_fit_reg: 0.1        # msq.tasks.inpaint fit_reg=
inpaint_fit_feet: false     # msq.tasks.inpaint fit_feet=
edit_steps: 1               # the paper predicts an edit in one iteration
edit_cfg: 1.0               # classifier-free guidance of editing (1 = none)
edit_remask: 1.0            # msq.tasks.edit remask= (fraction of the source's tokens redrawn)
edit_residual: false        # msq.tasks.edit residual= (source + what the edit changed)
seed: 0                     # first seed; repeats use seed, seed+1, ...
out: outputs/eval/motion_tasks   # writes OUT.md and OUT.json
force: false                # recompute finished sections
threads: 1                  # torch threads; 0 = torch's default
progress: true              # a progress bar per section (stderr)
