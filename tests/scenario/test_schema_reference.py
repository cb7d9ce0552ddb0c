"""The scenario reference (``trackmpc schema``, docs/scenario-reference.md) is generated from the
schema, covers every key of every block and is up to date."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel

from trackmpc.cli import main
from trackmpc.cli.schema import scenario_reference
from trackmpc.reference import ReferenceShape
from trackmpc.scenario.course_blocks import TerrainSpec
from trackmpc.scenario.spec import Scenario

DOC = Path(__file__).resolve().parents[2] / "docs" / "scenario-reference.md"


def test_the_docs_copy_is_up_to_date():
    assert DOC.read_text() == scenario_reference(), (
        "docs/scenario-reference.md is stale: run `trackmpc schema > docs/scenario-reference.md`"
    )


def test_trackmpc_schema_prints_it(capsys):
    assert main(["schema"]) == 0
    assert capsys.readouterr().out == scenario_reference()


def _rows(text):
    return {
        line.split("|")[1].strip().strip("`"): [c.strip() for c in line.split("|")[2:-1]]
        for line in text.splitlines()
        if line.startswith("| `")
    }


def test_every_key_of_every_block_is_there_with_type_default_unit_and_range():
    rows = _rows(scenario_reference())
    for key, info in Scenario.model_fields.items():
        assert key in rows
        model = info.annotation
        if (
            isinstance(model, type)
            and issubclass(model, BaseModel)
            and key != "terrain"
            and key != "controller_vehicle"
        ):
            for sub in model.model_fields:
                assert f"{key}.{sub}" in rows, f"{key}.{sub} missing"
    # the controller keys (the docstring used to say "see below" with nothing below)
    assert rows["controller.horizon_steps"][:4] == [
        "integer or null",
        "null (preset: 12)",
        "–",
        ">= 1",  # OcpConfig.horizon_steps: a positive integer
    ]
    assert rows["reference.speed_mps"][1:4] == ["0.4", "m/s", "> 0, <= 3"]
    assert rows["controller.deadline_s"][2] == "s"
    assert rows["vehicle.rated_torque_nm"][1:3] == ["60", "N m"]


def test_the_free_form_blocks_are_documented_too():
    text = scenario_reference()
    for kind in TerrainSpec.model_fields["kind"].annotation.__args__:
        assert f"### `kind: {kind}`" in text
    for shape in ReferenceShape:
        assert f"| `{shape.value}` |" in text
    rows = _rows(text)
    assert rows["slip.pole_shift_friction"][3] == "a number > 0 (inf allowed)"
    assert "correlation_length_m" in rows
