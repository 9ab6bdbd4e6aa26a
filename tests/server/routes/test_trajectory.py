"""The trajectory endpoint: the stored frames as JSON for the page's plots, thinned."""

from __future__ import annotations

import numpy as np

from tests.server.conftest import LONG, Lab
from tests.server.routes.test_files import h5_frames


def test_trajectory_matches_the_hdf5_frames(finished_run: tuple[Lab, dict, dict]) -> None:
    lab, who, run = finished_run
    data = lab.client.get(f"/api/runs/{run['id']}/trajectory", headers=who).json()
    h5 = h5_frames(lab.client.get(run["links"]["files"]["particles.h5"], headers=who).content)
    assert data["frames"] == 51 and data["grains"] == 1 and data["ids"] == [0]
    np.testing.assert_array_equal(data["time"], h5["frames/time"])
    np.testing.assert_array_equal(data["position"], h5["frames/position"])
    np.testing.assert_array_equal(data["velocity"], h5["frames/velocity"])


def test_trajectory_is_thinned_keeping_the_ends(finished_run: tuple[Lab, dict, dict]) -> None:
    lab, who, run = finished_run
    url = f"/api/runs/{run['id']}/trajectory"
    data = lab.client.get(url, params={"max_frames": 10}, headers=who).json()
    full = lab.client.get(url, headers=who).json()
    assert len(data["time"]) == len(data["position"]) == 10
    assert data["time"][0] == full["time"][0] and data["time"][-1] == full["time"][-1]
    assert data["frames"] == 51
    assert lab.client.get(url, params={"max_frames": 1}, headers=who).status_code == 422


def test_trajectory_of_others_or_unfinished_runs_is_refused(lab: Lab) -> None:
    ana, ben = lab.student("ana"), lab.student("ben")
    run = lab.submit(ana, LONG)
    url = f"/api/runs/{run['id']}/trajectory"
    assert lab.client.get(url, headers=ben).status_code == 404
    assert lab.client.get(url, headers=ana).status_code == 409
    lab.client.delete(f"/api/runs/{run['id']}", headers=ana)
