"""The Dask parameter sweep of examples/sweep_dask.py: a Monte-Carlo study of the FMU through
fmpy on a dask.distributed LocalCluster of two worker processes, reached by its scheduler
address exactly as a real cluster would be. It must run every variant, report the one the FMU
refuses instead of dying, and give bit-identical results to the same runs done serially.
"""
from __future__ import annotations

import importlib.util
import os

import numpy as np
import pandas as pd
import pytest

N_RANDOM = 24  # plus one invalid variant: 25 in all


@pytest.fixture(scope="module")
def sweep_mod(repo_root):
    path = repo_root / "examples" / "sweep_dask.py"
    spec = importlib.util.spec_from_file_location("sweep_dask", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def cluster(sweep_mod):
    c = sweep_mod.local_cluster(2)
    yield c
    c.close()


@pytest.fixture(scope="module")
def results(sweep_mod, cluster, fmu_path):
    from distributed import Client

    vs = sweep_mod.variants(N_RANDOM)
    # Connect by address, as to a remote scheduler: nothing local is shared but the address.
    with Client(cluster.scheduler_address) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        df = sweep_mod.run_on_cluster(client, fmu_path, vs)
    ref = sweep_mod.run_serial(fmu_path, vs)
    return vs, df, ref


def test_every_variant_runs_on_the_two_worker_processes(results):
    vs, df, _ = results
    assert len(vs) == N_RANDOM + 1 >= 21
    assert isinstance(df, pd.DataFrame) and list(df["id"]) == list(range(len(vs)))
    ok = df[df.status == "ok"]
    assert len(ok) == N_RANDOM
    workers = set(df.worker)
    assert len(workers) == 2, workers
    assert not any(w.endswith(f":{os.getpid()}") for w in workers), "ran on the workers, not here"
    assert all(len(d) == 64 for d in ok.digest)


def test_the_invalid_variant_is_a_row_with_the_fmus_sentence(results):
    _, df, _ = results
    bad = df[df.status != "ok"]
    assert len(bad) == 1
    row = bad.iloc[0]
    assert row["friction.F_c"] > row["friction.F_s"]
    assert "fmi2ExitInitializationMode" in row.error
    assert "friction.F_c = 450 N exceeds friction.F_s = 300 N" in row.error, row.error
    assert np.isnan(row.t_rise) and row.digest == ""


def test_cluster_results_are_bit_identical_to_the_serial_runs(sweep_mod, results):
    _, df, ref = results
    assert sweep_mod.compare(df, ref) == []
    # compare() must be able to fail: one flipped bit in one metric is a difference.
    broken = ref.copy()
    broken.loc[3, "p_B_max"] = np.nextafter(broken.loc[3, "p_B_max"], np.inf)
    assert sweep_mod.compare(df, broken) == [
        f"variant 3: p_B_max {df.loc[3, 'p_B_max']!r} vs {broken.loc[3, 'p_B_max']!r}"]


def test_results_are_physical(results):
    _, df, _ = results
    ok = df[df.status == "ok"]
    assert np.all(ok.steps == 601)
    assert np.all((ok.t_rise > 0.03) & (ok.t_rise < 0.2)), ok.t_rise.describe()
    assert np.all((ok.overshoot >= 0) & (ok.overshoot < 0.2))
    assert np.all(np.abs(ok.error_final) < 1e-3)
    assert np.all(ok.p_min > 0) and np.all(ok.p_B_max < 1.5 * ok.p_S)
    # A stiffer supply moves the piston faster: rise time falls with p_S.
    assert np.corrcoef(ok.p_S, ok.t_rise)[0, 1] < -0.5


def test_the_script_runs_against_a_scheduler_address(sweep_mod, cluster, fmu_path, tmp_path,
                                                     capsys):
    out = tmp_path / "sweep.csv"
    rc = sweep_mod.main(["--fmu", fmu_path, "--scheduler", cluster.scheduler_address,
                         "-n", "20", "--compare", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "bit-identical" in text and "variant 20 failed" in text
    table = pd.read_csv(out)
    assert len(table) == 21 and (table.status == "ok").sum() == 20
