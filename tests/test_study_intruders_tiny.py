"""The intruders study's plan (issue 16): the single intruder, a side-by-side pair at
1.5 D and a tandem pair at 2 D at tiny scale, each pair in the single intruder's bed
grown by its offset.  (The study's end-to-end run at tiny scale is not in the suite yet:
the suite is at its time budget; it was run by hand, see the README.)"""

import pytest
from graindrag.studies import plan


def test_the_intruders_plan_widens_and_lengthens_each_pair_s_bed():
    runs = plan.plan("intruders", "tiny")
    single = [r for r in runs if r.params["arrangement"] == "single"][0].scenario
    D = single.intruder.diameter_m
    for r in runs:
        sc, p = r.scenario, r.params
        if p["arrangement"] == "single":
            assert not sc.companions
            continue
        (c,) = sc.companions
        assert [c.along_m, c.across_m] == pytest.approx([p["along_D"] * D, p["across_D"] * D])
        assert sc.bed.length_x_m == pytest.approx(single.bed.length_x_m + abs(c.along_m))
        assert sc.bed.length_z_m == pytest.approx(single.bed.length_z_m + abs(c.across_m))
        # the companion's far-side image is as far as the single intruder's own image
        assert sc.bed.length_z_m - abs(c.across_m) == pytest.approx(single.bed.length_z_m)
    assert {r.params["arrangement"] for r in runs} == {"single", "side by side", "tandem"}
