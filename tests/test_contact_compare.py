"""docs/contact_models.md's figures are what the runs give: the comparison table (the paper's scenario and the
4-axle wet patch under both laws) and the creep-force curves' peaks."""

import re

import numpy as np
import pytest
import yaml

from conftest import REPO
from railgrip_core.model.contact import contact_from_mapping
from railgrip_core.studies.contact_compare import creep_curves, figures, table_rows, under
from railgrip_core.model.params import load_params_file
from railgrip_core.runs.scenario import load_scenario

PAGE = (REPO / "docs" / "contact_models.md").read_text()
CONTACT = yaml.safe_load((REPO / "config/scenarios/polach_emu_wet_patch.yaml").read_text())["contact"]


@pytest.mark.parametrize("name, path", [("paper", "config/scenarios/paper_emu.yaml"),
                                        ("4-axle wet patch", "config/scenarios/emu_full_wet_patch.yaml")])
@pytest.mark.parametrize("law, contact", [("lewandowski", None), ("polach", CONTACT)])
def test_the_pages_comparison_table_is_the_runs(name, path, law, contact):
    rows = table_rows(name, law, figures(under(load_scenario(REPO / path), contact)))
    for row in rows:
        assert row in PAGE, row


def test_the_pages_curve_peaks_are_the_laws():
    p = load_params_file(REPO / "config/emu_bo2222bo.yaml")
    law = contact_from_mapping(CONTACT, "polach_emu_wet_patch.yaml")
    w = np.linspace(0.0, 5.0, 50001)
    section = PAGE[PAGE.index("| v [m/s] | paper: peak"):]
    for v in (1, 5, 20, 50):
        paper, polach = creep_curves(p, law, 2.0 * v, w)
        row = re.search(rf"^\s*\| {v} \| ([\d.]+) at ([\d.]+) \| ([\d.]+) at ([\d.]+) \|$", section, flags=re.M)
        t0, w0, t1, w1 = (float(x) for x in row.groups())
        assert paper.max() / 1e3 == pytest.approx(t0, abs=0.005) and w[paper.argmax()] == pytest.approx(w0, abs=0.0051)
        assert polach.max() / 1e3 == pytest.approx(t1, abs=0.005) and w[polach.argmax()] == pytest.approx(w1, abs=0.0051)
