"""The anti-slip benchmark family under a chosen contact law (`bench-control --contact`, the family key
`contact`): every case runs under that law, the rest of each case unchanged."""

import pytest

from railgrip_core.studies.bench_cli import contact_block
from railgrip_core.errors import RailgripError
from railgrip_core.model.polach import Polach
from railgrip_core.sweep.family import load_family

FAMILY = "config/benchmarks/antislip_family.yaml"


def test_contact_runs_every_case_under_that_law_and_changes_nothing_else():
    block = contact_block("config/scenarios/polach_emu_wet_patch.yaml")
    assert block["model"] == "polach" and block["friction_coefficient"] == 0.2608
    paper = load_family(FAMILY)
    polach = load_family(FAMILY, block)
    assert len(paper.cases) == len(polach.cases) == 30
    for a, b in zip(paper.cases, polach.cases):
        assert "contact" not in a.doc and b.doc["contact"] == block
        assert {k: v for k, v in b.doc.items() if k not in ("contact", "torque")} == {
            k: v for k, v in a.doc.items() if k != "torque"}
        # the demand is the case's ratio to the patch's holding torque under the law's own T0 (Polach: mu0 Q =
        # 0.2608 x 84366 N = 22 002.7 N against the parameter file's 22 000 N)
        assert b.demand / b.hold == pytest.approx(a.demand / a.hold, rel=1e-12)
        assert b.hold / a.hold == pytest.approx(0.2608 * 84366.0 / 22000.0, rel=1e-3)
        assert isinstance(b.scenario().contact, Polach) and a.scenario().contact is None
    assert load_family(FAMILY, "lewandowski").cases[0].doc["contact"] == "lewandowski"


def test_a_contact_file_without_the_key_is_refused(tmp_path):
    bad = tmp_path / "none.yaml"
    bad.write_text("vehicle: {axles: [{position: 0.0}]}\n")
    with pytest.raises(RailgripError, match="has no `contact:` key"):
        contact_block(str(bad))
