"""Several bringup runs at a time, each in its own ROS domain (piezo_sim/bringup/lanes.py)."""

import threading

from piezo_sim.bringup.lanes import lane_domains, run_in_lanes


def test_each_lane_has_the_next_domain_of_env_sh_range():
    assert lane_domains(1, base=7) == [7]
    assert lane_domains(3, base=100) == [100, 101, 1]  # 1..101 wraps around
    assert lane_domains(2, base=0) == [0, 1]  # ROS_DOMAIN_ID unset: domain 0, then 1


def test_jobs_at_the_same_time_never_share_a_domain_and_come_back_in_order():
    running: dict[int, int] = {}
    both = threading.Barrier(2, timeout=10.0)  # the first two jobs overlap for certain
    lock = threading.Lock()
    seen = []

    def job(index, domain):
        with lock:
            assert domain not in running, (domain, running)
            running[domain] = index
            seen.append(domain)
        if index < 2:
            both.wait()
        with lock:
            del running[domain]
        return index

    jobs = [lambda domain, i=i: job(i, domain) for i in range(6)]
    assert run_in_lanes(jobs, 2) == list(range(6))
    assert set(seen) == set(lane_domains(2))


def test_one_lane_runs_in_the_environments_domain_one_job_after_the_other():
    order = []
    jobs = [lambda domain, i=i: order.append((i, domain)) or i for i in range(3)]
    assert run_in_lanes(jobs, 1) == [0, 1, 2]
    assert order == [(0, None), (1, None), (2, None)]
