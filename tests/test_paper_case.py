"""The `trackwear paper` case (issue 6): our tables beside the paper's, written as Parquet."""

import pandas as pd
import pytest

from models import comfort, pavement
from pipeline import paper


def test_paper_tables_are_consistent_and_written(tmp_path, capsys):
    t = paper.main(out_dir=tmp_path, seconds=25.0, seed=2)
    out = capsys.readouterr().out
    for title in ("Table 4", "Table 6", "Table 7", "Table 9"):
        assert title in out
    for name in ("table4", "table6", "table7", "table9"):
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "paper" / f"{name}.parquet"),
                                      t[name])
    t4, t6, t9 = t["table4"], t["table6"], t["table9"]
    # eq 2 and eq 4 identities on our own a_w
    assert t4.evdv.to_numpy() == pytest.approx(1.4 * t4.a_w_m_s2.to_numpy() * 28800 ** 0.25)
    assert t6.l_aw_db.to_numpy() == pytest.approx(comfort.l_aw(t4.a_w_m_s2.to_numpy()))
    # Table 9 with the paper's P_s is eq 8 at our P_d; the paper's own column is carried along
    model = pavement.PavementModel.from_paper()
    row = t9[(t9.strategy == "passive") & (t9.passes == 105_120)].iloc[0]
    assert row.delta_p_paper_ps_mm == pytest.approx(
        pavement.deformation_from_load_mm(105_120, 98.85, row.p_d_kn, model))
    assert row.paper_delta_p_mm == 3.98
    assert set(t4.strategy) == set(paper.STRATEGIES)
    assert (t4.loc[t4.strategy == "passive", "reduction_vs_passive_pct"] == 0).all()


def test_paper_rejects_too_short_run(tmp_path):
    with pytest.raises(ValueError, match="seconds must be >= 20"):
        paper.main(out_dir=tmp_path, seconds=5.0)
    assert not (tmp_path / "paper").exists()
