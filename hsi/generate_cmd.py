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

from hsi.pipeline import PipelineConfig


@dataclass
class GenerateSceneConfig(PipelineConfig):
    """The pipeline's settings plus where and what to write."""

    out: str = "outputs/generate"
    render: bool = False
    exporters: list[str] = field(default_factory=lambda: ["npz", "bvh", "glb"])


def check(cfg: GenerateSceneConfig) -> None:
    """Plugin names and the output folder, before anything is loaded or written."""
    from hsi.plugins import get
    from msq_hsi.atomic import writable_dir

    for kind, names in (("generator", [cfg.generator]), ("planner", [cfg.planner]),
                        ("sampler_hook", cfg.hooks), ("scene_loader", [cfg.loader]),
                        ("scorer", [cfg.scorer]), ("exporter", cfg.exporters)):
        for name in names:
            get(kind, name)
    unknown = set(cfg.hook_options) - set(cfg.hooks)
    if unknown:
        raise ValueError(f"hook_options for {sorted(unknown)}, which hooks= does not name "
                         f"(hooks={cfg.hooks})")
    writable_dir(cfg.out)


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
