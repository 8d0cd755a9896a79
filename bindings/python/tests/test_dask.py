"""The Dask example on a small LocalCluster: the result does not depend on the chunking, and a
chunk run on the cluster equals the same chunk run here."""

import importlib.util
import pathlib
import sys

import pandas as pd
import pytest

import hvdcflow

distributed = pytest.importorskip("dask.distributed")

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "dcs3_montecarlo.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("dcs3_montecarlo", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    c = distributed.Client(cluster)
    # The example is not an installed module: the workers import it from the uploaded file.
    c.upload_file(str(EXAMPLE))
    yield c
    c.close()
    cluster.close()


def test_montecarlo_on_a_local_cluster(example, client, dcs3):
    res = example.run(client, dcs3, scenarios=24, chunk=5, hours=12)
    assert list(res.index) == list(range(24))
    assert (res.failed_steps == 0).all()
    assert (res.worst_loading_percent > 0).all() and (res.losses_mwh > 0).all()
    assert (res.hours_target_met <= 12).all()
    # The same scenarios in other chunks, and one chunk solved here, give the same rows.
    again = example.run(client, dcs3, scenarios=24, chunk=24, hours=12)
    pd.testing.assert_frame_equal(res, again)
    local = example.run_chunk(dcs3, list(range(5, 10)), 12)
    pd.testing.assert_frame_equal(res.loc[5:9], local)


def test_scenario_profiles_are_seeded(example):
    a = example.scenario_profile(3, 48)
    b = example.scenario_profile(3, 48)
    pd.testing.assert_frame_equal(a, b)
    assert not a.equals(example.scenario_profile(4, 48))
    assert list(a.columns) == ["Bb-C2.p_mw", "Bb-D1.p_mw", "SPDC-1.p_target_pu"]
    assert (a["Bb-D1.p_mw"] <= 950 * 0.95 + 1e-9).all()
