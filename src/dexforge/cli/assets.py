"""``dexforge assets``: list the robot and object registries."""

from __future__ import annotations

import typer

from dexforge.cli._common import echo_json


def assets_listing() -> dict:
    from dexforge.assets import OBJECTS, ROBOTS

    robots = []
    for rid, asset in ROBOTS.items():
        i = asset.info
        robots.append(
            {
                "id": rid,
                "description": i.description,
                "dof": len(i.joints),
                "joints": list(i.joints),
                "joint_groups": {k: list(v) for k, v in i.joint_groups.items()},
                "fingertip_sites": dict(i.fingertip_sites),
                "palm_site": i.palm_site,
                "floating": i.floating,
                "source": i.source,
                "license": i.license,
            }
        )
    objects = []
    for oid, asset in OBJECTS.items():
        d = asset.info.as_prompt_dict()
        d["id"] = oid
        d["size"] = d.pop("size_m")
        d["mass"] = d.pop("mass_kg")
        d["upright"] = asset.info.upright
        d["fixed_base"] = asset.info.fixed_base
        d["source"] = asset.info.source
        d["license"] = asset.info.license
        objects.append(d)
    return {"robots": robots, "objects": objects}


def register(app: typer.Typer) -> None:
    @app.command("assets")
    def assets(json_out: bool = typer.Option(False, "--json", help="Print machine-readable JSON.")):
        """List the registered robots and objects (with their semantic metadata)."""
        listing = assets_listing()
        if json_out:
            echo_json(listing)
            return
        typer.echo(f"robots ({len(listing['robots'])}):")
        for r in listing["robots"]:
            typer.echo(f"  {r['id']:<16} {r['dof']:>3} DoF  {r['description']}")
        typer.echo(f"objects ({len(listing['objects'])}):")
        for o in listing["objects"]:
            size = "x".join(f"{s:.3f}" for s in o["size"])
            typer.echo(f"  {o['id']:<28} {o['kind']:<11} {o['category']:<12} {size} m  {o['mass']:.3f} kg")
