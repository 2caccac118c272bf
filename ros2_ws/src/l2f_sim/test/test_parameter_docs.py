"""docs/parameters.md is what the nodes' parameter tables generate."""

from l2f_sim.parameter_docs import DOC, TABLES, main, render


def test_the_parameter_reference_is_up_to_date():
    assert DOC.is_file(), f"{DOC} is missing: ./l2f params --out {DOC}"
    assert DOC.read_text() == render(), f"{DOC} is out of date: ./l2f params --out {DOC}"
    assert main(["--check"]) == 0


def test_every_node_table_has_a_section(tmp_path):
    text = render()
    for table in TABLES:
        assert f"## `{table.node}`" in text
        for spec in table.specs:
            assert f"| `{spec.name}` |" in text
    stale = tmp_path / "parameters.md"
    stale.write_text("old\n")
    assert main(["--check", "--out", str(stale)]) == 1
