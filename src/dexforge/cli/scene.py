"""``dexforge scene validate|render|export`` and ``dexforge demo``."""

from __future__ import annotations

from pathlib import Path

import typer

from dexforge.cli._common import echo_json, fail

scene_app = typer.Typer(help="Validate, render and export scene YAML files.", no_args_is_help=True)


def _load(file: Path):
    from dexforge.errors import ConfigError
    from dexforge.scene import load_scene

    try:
        return load_scene(file)
    except ConfigError as exc:
        fail(str(exc))


@scene_app.command("validate")
def validate(
    file: Path = typer.Argument(..., help="Scene YAML file."),
    build: bool = typer.Option(True, help="Also compile the scene (catches asset and joint-name errors)."),
    json_out: bool = typer.Option(False, "--json"),
):
    """Exit 0 when FILE is a valid scene; otherwise exit 1 with a message naming the field path."""
    from dexforge.errors import DexforgeError

    cfg = _load(file)
    if build:
        from dexforge.scene.builder import build_scene

        try:
            built = build_scene(cfg)
        except DexforgeError as exc:
            fail(f"{file}: {exc}")
        info = {"valid": True, "name": cfg.name, "nq": built.model.nq, "nu": built.model.nu, "objects": len(cfg.objects)}
    else:
        info = {"valid": True, "name": cfg.name, "objects": len(cfg.objects)}
    if json_out:
        echo_json(info)
    else:
        typer.echo(f"{file}: valid ({len(cfg.objects)} objects, robot {cfg.robot.name})")


@scene_app.command("render")
def render(
    file: Path = typer.Argument(..., help="Scene YAML file."),
    out: Path = typer.Option(..., "--out", help="Output directory for <camera>.png."),
    width: int = typer.Option(640, "--width"),
    height: int = typer.Option(480, "--height"),
    settle: float = typer.Option(0.0, help="Seconds of physics to simulate before rendering."),
    depth: bool = typer.Option(False, help="Also write <camera>_depth.png."),
    segmentation: bool = typer.Option(False, help="Also write <camera>_seg.png."),
    json_out: bool = typer.Option(False, "--json"),
):
    """Render every camera of the scene to DIR/<camera>.png."""
    from dexforge.render.multiview import render_scene_views

    cfg = _load(file)
    paths = render_scene_views(cfg, out, width=width, height=height, settle_s=settle, depth=depth,
                               segmentation=segmentation)
    if json_out:
        echo_json({k: str(v) for k, v in paths.items()})
    else:
        for p in paths.values():
            typer.echo(str(p))


@scene_app.command("export")
def export(
    file: Path = typer.Argument(..., help="Scene YAML file."),
    out: Path = typer.Option(..., "--out", help="Output MJCF path."),
):
    """Write the compiled scene as MJCF XML for inspection (e.g. in MuJoCo's viewer)."""
    from dexforge.scene.builder import build_scene
    from dexforge.utils.io import atomic_write_text

    built = build_scene(_load(file))
    atomic_write_text(out, built.to_xml())
    typer.echo(str(out))


@scene_app.command("import")
def import_(
    file: Path = typer.Argument(..., help="JSON list of {name, mesh, T_world_object (4x4), static}."),
    out: Path = typer.Option(..., "--out", help="Scene YAML to write."),
    robot: str = typer.Option("franka_gripper", help="Robot of the scene."),
    instruction: str = typer.Option("", help="Instruction stored in the scene."),
    json_out: bool = typer.Option(False, "--json"),
):
    """Real-to-sim: place reconstructed meshes at their estimated poses (static ones fixed) in a scene YAML."""
    from dexforge.errors import ConfigError
    from dexforge.scene.importer import import_scene

    try:
        path = import_scene(file, out, robot=robot, instruction=instruction)
    except ConfigError as exc:
        fail(f"{file}: {exc}")
    if json_out:
        echo_json({"scene": str(path)})
    else:
        typer.echo(str(path))


def register(app: typer.Typer) -> None:
    app.add_typer(scene_app, name="scene")
