"""The command line's process setup (jaxcalli.cli.runtime): one BLAS thread unless the user chose."""

from threadpoolctl import threadpool_info, threadpool_limits

from jaxcalli.cli.runtime import single_blas_thread


def test_blas_runs_on_one_thread_unless_the_user_set_it(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    assert single_blas_thread() is False  # the user's setting wins: nothing is changed
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")
    threadpool_limits(limits=2, user_api="blas")  # as OpenBLAS starts on a 2-core machine (tests set 1 before import)
    assert single_blas_thread() is True
    blas = [i for i in threadpool_info() if i["user_api"] == "blas"]
    assert blas and all(i["num_threads"] == 1 for i in blas)
