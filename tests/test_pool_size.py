"""slots = "auto": which pool a call flies (det.pool_size), as measured by bench/bench_slots.py."""
from det.pool_size import auto_sizes, auto_slots, least_batch


def test_auto_picks_the_pools_the_bench_found_fastest():
    """On two devices the flagship's 1,474-branch call flies 256 slots (128: 1.3x slower, 512
    and 768: 2.1x, bench/README.md) and the fine study's 10,319 flies 768, the batch-last
    kernel's fastest pool; a handful of rows the smallest pool."""
    assert auto_sizes(2) == [128, 256, 768]
    assert auto_slots(1_474, 2) == 256
    assert auto_slots(10_319, 2) == 768
    assert auto_slots(10, 2) == 128 and auto_slots(10, 1) == 64


def test_auto_grows_with_the_rows():
    sizes = [auto_slots(n, 2) for n in range(1, 20_000, 7)]
    assert sizes == sorted(sizes) and set(sizes) == set(auto_sizes(2))


def test_best_first_rounds_fill_the_pool():
    assert least_batch(256, 2) == 256
    assert least_batch("auto", 2) >= auto_sizes(2)[0] and auto_slots(least_batch("auto", 2), 2) == 128
