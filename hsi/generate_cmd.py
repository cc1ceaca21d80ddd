"""`hsi generate`: the pipeline (`hsi.pipeline`) as a command (configs/hsi_generate.yaml).

    hsi generate scene=demo:living_room text="sit on the sofa next to the table" out=DIR
                 [num=N seed=S generator=control planner=astar hooks=[rerank] loader=auto
                  start=[x,y] render=true precision=bf16 ...]

Every setting is checked before any work: plugin names against the registry (the error lists
the registered ones), the output folder for writing (one line, nothing written). Then the
request runs, the printed lines say what was understood from the sentence, and the files of
`hsi.generate_report` are written into `out`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from hsi.pipeline import PipelineConfig, make_hooks


@dataclass
class GenerateSceneConfig(PipelineConfig):
    """The pipeline's settings plus where and what to write."""

    out: str = "outputs/generate"
    render: bool = False
    exporters: list[str] = field(default_factory=lambda: ["npz", "bvh", "glb"])


def check(cfg: GenerateSceneConfig) -> None:
    """Plugin names and the output folder, before anything is loaded or written."""
    from hsi.plugins import get
    from hsi.scene_condition import check_source
    from msq_hsi.atomic import check_folder

    if not cfg.exporters:  # the run would succeed and write no motion file at all
        raise ValueError("exporters=[]: expected at least one exporter plugin, e.g. "
                         "exporters=[npz] (each writes one file per motion)")
    for kind, names in (("generator", [cfg.generator]), ("planner", [cfg.planner]),
                        ("sampler_hook", cfg.hooks), ("scene_loader", [cfg.loader]),
                        ("scorer", [cfg.scorer]), ("exporter", cfg.exporters)):
        for name in names:
            get(kind, name)
    unknown = set(cfg.hook_options) - set(cfg.hooks)
    if unknown:
        raise ValueError(f"hook_options for {sorted(unknown)}, which hooks= does not name "
                         f"(hooks={cfg.hooks})")
    make_hooks(cfg)  # the hooks' options, checked by building them (cheap)
    check_source(cfg.affordance, cfg.affordance_checkpoint, cfg.affordance_motion)
    check_folder(cfg.out)  # created only when the results are written


def main(overrides: list[str]) -> dict:
    from hsi.generate_report import save, understood
    from hsi.pipeline import run
    from msq.config import compose

    cfg = compose("hsi_generate", overrides, GenerateSceneConfig)
    check(cfg)
    pipeline = PipelineConfig(**{f.name: getattr(cfg, f.name) for f in fields(PipelineConfig)})
    result = run(pipeline)
    print(understood(result))
    record = save(result, cfg.out, render=cfg.render, exporters=cfg.exporters)
    print(f"wrote {cfg.out}/: {', '.join(record['files'])}")
    return record
