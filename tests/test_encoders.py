"""ESCExtractor and FixedPermutationExtractor: invariances, nearest-k selection, ordering, pooling, warnings, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from torch import nn

from sb3_edsac.encoders import (
    DEFAULT_VIRTUAL_DISTANCE,
    ESCExtractor,
    FixedPermutationExtractor,
    InjectivityWarning,
    check_set_space,
)
from sb3_edsac.encoders.esc import PAPER_NET_ARCH

# Sum pooling is invariant up to the order of float additions (float32, values O(1)).
SUM_ATOL = 1e-5


def set_space(n_max: int = 6, d1: int = 4, d2: int = 3, keys: tuple[str, str, str] = ("vehicles", "mask", "ego")):
    return spaces.Dict(
        [
            (keys[0], spaces.Box(-np.inf, np.inf, (n_max, d1), np.float32)),
            (keys[1], spaces.Box(0.0, 1.0, (n_max,), np.float32)),
            (keys[2], spaces.Box(-np.inf, np.inf, (d2,), np.float32)),
        ]
    )


def random_batch(gen: th.Generator, batch: int = 8, n_max: int = 6, d1: int = 4, d2: int = 3) -> dict[str, th.Tensor]:
    """Real rows first (counts 0..n_max, incl. an empty and a full set), padded rows zeros."""
    vehicles = th.randn(batch, n_max, d1, generator=gen)
    counts = th.arange(batch) % (n_max + 1)
    mask = (th.arange(n_max).expand(batch, n_max) < counts[:, None]).float()
    vehicles = vehicles * mask[..., None]
    return {"vehicles": vehicles, "mask": mask, "ego": th.randn(batch, d2, generator=gen)}


def shuffle_rows(obs: dict[str, th.Tensor], gen: th.Generator, garbage: bool = True) -> dict[str, th.Tensor]:
    """Random permutation of all rows per sample (moves real rows and padding), padded contents replaced."""
    batch, n_max, d1 = obs["vehicles"].shape
    perm = th.argsort(th.rand(batch, n_max, generator=gen), dim=1)
    vehicles = obs["vehicles"].gather(1, perm[..., None].expand(-1, -1, d1))
    mask = obs["mask"].gather(1, perm)
    if garbage:  # padded rows get arbitrary large contents, incl. inf
        junk = 1e3 * th.randn(batch, n_max, d1, generator=gen)
        junk[..., 0] = th.inf
        vehicles = th.where(mask[..., None] > 0.5, vehicles, junk)
    return {"vehicles": vehicles, "mask": mask, "ego": obs["ego"].clone()}


def dict_space(vehicles_shape: tuple[int, ...], mask_shape: tuple[int, ...]) -> spaces.Dict:
    return spaces.Dict(
        {"vehicles": spaces.Box(-1, 1, vehicles_shape), "mask": spaces.Box(0, 1, mask_shape), "ego": spaces.Box(-1, 1, (3,))}
    )


EXTRACTORS = [
    (ESCExtractor, {"net_arch": (16, 16)}),
    (ESCExtractor, {"net_arch": (16,), "pooling": "mean"}),
    (ESCExtractor, {"net_arch": (16,), "pooling": "max"}),
    (ESCExtractor, {"net_arch": (16,), "nearest_k": 3}),
    (FixedPermutationExtractor, {"k": 4}),
    (FixedPermutationExtractor, {"k": 8}),
]


@pytest.mark.parametrize(("cls", "kwargs"), EXTRACTORS)
def test_permutation_and_padding_invariance(cls, kwargs):
    th.manual_seed(0)
    extractor = cls(set_space(), **kwargs)
    gen = th.Generator().manual_seed(1)
    obs = random_batch(gen)
    with th.no_grad():
        ref = extractor(obs)
        assert ref.shape == (8, extractor.features_dim)
        assert th.isfinite(ref).all()
        for _ in range(5):
            out = extractor(shuffle_rows(obs, gen))
            # Sum/mean pooling over all rows changes the float addition order; selection/sorting/max are exact.
            exact = cls is FixedPermutationExtractor or kwargs.get("pooling") == "max" or "nearest_k" in kwargs
            if exact:
                assert th.equal(out, ref)
            else:
                th.testing.assert_close(out, ref, atol=SUM_ATOL, rtol=0)


def test_esc_differs_when_a_real_row_changes():
    # The invariance test must be able to fail: a real row does change the encoding.
    th.manual_seed(0)
    extractor = ESCExtractor(set_space(), net_arch=(16,))
    obs = random_batch(th.Generator().manual_seed(2))
    changed = {k: v.clone() for k, v in obs.items()}
    changed["vehicles"][6, 0] += 1.0  # sample 6 has 6 real rows
    with th.no_grad():
        assert not th.allclose(extractor(obs)[6], extractor(changed)[6])
        assert th.equal(extractor(obs)[:6], extractor(changed)[:6])


def test_esc_sum_matches_hand_computation():
    th.manual_seed(0)
    extractor = ESCExtractor(set_space(), net_arch=(8,), encoding_dim=25)
    obs = random_batch(th.Generator().manual_seed(3))
    with th.no_grad():
        out = extractor(obs)
        for b in range(8):
            real = obs["mask"][b] > 0.5
            expected = extractor.h(obs["vehicles"][b][real]).sum(0) if real.any() else th.zeros(25)
            th.testing.assert_close(out[b, :25], expected, atol=SUM_ATOL, rtol=0)
            assert th.equal(out[b, 25:], obs["ego"][b])
    assert extractor.features_dim == 25 + 3


@pytest.mark.parametrize("pooling", ["mean", "max"])
def test_mean_and_max_pooling_ignore_padding(pooling):
    th.manual_seed(0)
    extractor = ESCExtractor(set_space(), net_arch=(8,), pooling=pooling)
    gen = th.Generator().manual_seed(4)
    obs = shuffle_rows(random_batch(gen), gen)  # padding full of junk/inf
    with th.no_grad():
        out = extractor(obs)
        d3 = extractor.encoding_dim
        for b in range(8):
            real = obs["mask"][b] > 0.5
            if not real.any():
                assert th.equal(out[b, :d3], th.zeros(d3))  # empty set pools to zeros
                continue
            enc = extractor.h(obs["vehicles"][b][real])
            expected = enc.mean(0) if pooling == "mean" else enc.amax(0)
            th.testing.assert_close(out[b, :d3], expected, atol=SUM_ATOL, rtol=0)


def test_esc_gradients_finite_with_inf_padding():
    th.manual_seed(0)
    extractor = ESCExtractor(set_space(), net_arch=(8,), pooling="max")
    gen = th.Generator().manual_seed(5)
    extractor(shuffle_rows(random_batch(gen), gen)).sum().backward()
    assert all(th.isfinite(p.grad).all() for p in extractor.parameters())


def test_nearest_k_selects_the_nearest_rows():
    th.manual_seed(0)
    extractor = ESCExtractor(set_space(n_max=6, d1=3, d2=1), net_arch=(8,), nearest_k=2, encoding_dim=7)
    # distance over columns (0, 1): 5, 1, 3, padding (0 distance but not real), 2, 10
    rows = [[3.0, 4.0, 1.0], [1.0, 0.0, 2.0], [0.0, -3.0, 3.0], [0.0, 0.0, 9.0], [0.0, 2.0, 4.0], [6.0, 8.0, 5.0]]
    vehicles = th.tensor([rows])
    mask = th.tensor([[1.0, 1.0, 1.0, 0.0, 1.0, 1.0]])
    obs = {"vehicles": vehicles, "mask": mask, "ego": th.zeros(1, 1)}
    with th.no_grad():
        out = extractor(obs)[0, :7]
        expected = extractor.h(vehicles[0, [1, 4]]).sum(0)  # distances 1 and 2
    th.testing.assert_close(out, expected, atol=SUM_ATOL, rtol=0)


def test_nearest_k_with_fewer_real_rows_and_custom_columns():
    th.manual_seed(0)
    space = set_space(n_max=4, d1=3, d2=1)
    extractor = ESCExtractor(space, net_arch=(8,), nearest_k=3, encoding_dim=10, distance_columns=(1, 2))
    vehicles = th.tensor([[[0.0, 5.0, 0.0], [100.0, 1.0, 1.0], [7.0, 7.0, 7.0], [-50.0, 0.0, 0.5]]])
    mask = th.tensor([[1.0, 1.0, 0.0, 1.0]])
    with th.no_grad():
        out = extractor({"vehicles": vehicles, "mask": mask, "ego": th.zeros(1, 1)})[0, :10]
        expected = extractor.h(vehicles[0, [0, 1, 3]]).sum(0)  # only 3 real rows: all of them, padding excluded
    th.testing.assert_close(out, expected, atol=SUM_ATOL, rtol=0)


def test_fixed_permutation_hand_built_example():
    space = set_space(n_max=5, d1=3, d2=2)
    extractor = FixedPermutationExtractor(space, k=4)
    # distances: 5, padding, 1, 5 (tie with row 0, broken by column 0: -4 < 3), 2
    vehicles = th.tensor([[[3.0, 4.0, 1.0], [9.0, 9.0, 9.0], [0.0, 1.0, 2.0], [-4.0, 3.0, 3.0], [2.0, 0.0, 4.0]]])
    mask = th.tensor([[1.0, 0.0, 1.0, 1.0, 1.0]])
    ego = th.tensor([[7.0, 8.0]])
    out = extractor({"vehicles": vehicles, "mask": mask, "ego": ego})
    expected = th.tensor([[0.0, 1.0, 2.0, 2.0, 0.0, 4.0, -4.0, 3.0, 3.0, 3.0, 4.0, 1.0, 7.0, 8.0]])
    assert th.equal(out, expected)
    assert extractor.features_dim == 4 * 3 + 2


def test_fixed_permutation_virtual_rows():
    space = set_space(n_max=3, d1=3, d2=1)
    vehicles = th.tensor([[[0.0, 2.0, 1.0], [5.0, 5.0, 5.0], [0.0, 0.0, 0.0]]])
    mask = th.tensor([[1.0, 0.0, 0.0]])
    obs = {"vehicles": vehicles, "mask": mask, "ego": th.tensor([[-1.0]])}
    out = FixedPermutationExtractor(space, k=4)(obs)  # k > N_max: extra slots are virtual too
    v = [DEFAULT_VIRTUAL_DISTANCE, 0.0, 0.0]
    assert th.equal(out, th.tensor([[0.0, 2.0, 1.0, *v, *v, *v, -1.0]]))
    custom = FixedPermutationExtractor(space, k=2, virtual_vehicle=[1.0, 2.0, 3.0])(obs)
    assert th.equal(custom, th.tensor([[0.0, 2.0, 1.0, 1.0, 2.0, 3.0, -1.0]]))


def test_fixed_permutation_on_scaled_rows_sorts_in_metres_and_fills_in_observation_units():
    """With the env's divisors (D_long / 50 m, D_lat / 3.75 m) the order is the physical one and the filler sits at
    100 m ahead (2.0 in observation units), not 100 observation units = 5 km away."""
    from edsac_envs.core import VEHICLE_SCALE

    space = set_space(n_max=3, d1=6, d2=1)
    scale = th.as_tensor(VEHICLE_SCALE)
    # Physical rows: a car 30 m ahead in the ego lane and one 5 m ahead in the lane to the left (6.2 m away, nearer);
    # in observation units the second row's D_lat (1.0) exceeds the first's D_long (0.6), so sorting the raw rows would
    # put the far car first.
    phys = th.tensor([[[30.0, 0.0, 0.0, 0.0, 4.5, 1.8], [5.0, 3.75, 0.0, 0.0, 4.5, 1.8], [0.0] * 6]])
    obs = {"vehicles": phys / scale, "mask": th.tensor([[1.0, 1.0, 0.0]]), "ego": th.zeros(1, 1)}
    fp = FixedPermutationExtractor(space, k=3, row_scale=VEHICLE_SCALE)
    out = fp(obs)[0, :18].view(3, 6) * scale
    th.testing.assert_close(out[0], phys[0, 1])  # nearest in metres first
    th.testing.assert_close(out[1], phys[0, 0])
    th.testing.assert_close(out[2], th.tensor([DEFAULT_VIRTUAL_DISTANCE, 0.0, 0.0, 0.0, 0.0, 0.0]))  # 100 m ahead
    assert fp(obs)[0, 12].item() == pytest.approx(DEFAULT_VIRTUAL_DISTANCE / float(VEHICLE_SCALE[0]))
    unscaled = FixedPermutationExtractor(space, k=3)(obs)[0, :6]  # the raw-unit order differs: the test can fail
    assert not th.equal(unscaled, fp(obs)[0, :6])
    with pytest.raises(ValueError, match="row_scale"):
        FixedPermutationExtractor(space, row_scale=[1.0, 0.0, 1.0, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("algo", ["dsac", "edsac_m6"])
def test_zoo_nearest_k_configs_use_the_envs_observation_divisors(algo: str):
    """The DSAC baseline and E-DSAC (M = 6) rank rows with the env's own scales (the fact lives in edsac_envs)."""
    import pathlib

    import yaml
    from edsac_envs.core import VEHICLE_SCALE

    text = (pathlib.Path(__file__).parents[1] / "zoo_configs" / f"{algo}.yml").read_text()
    cfg = yaml.safe_load(text)["edsac/Highway-v0"]
    kwargs = eval(cfg["policy_kwargs"], {"nn": nn, "get_class_by_name": lambda name: name})
    np.testing.assert_allclose(kwargs["features_extractor_kwargs"]["row_scale"], VEHICLE_SCALE)


def test_esc_nearest_k_ranks_scaled_rows_in_metres():
    """E-DSAC (M = 1) on scaled rows keeps the car nearest in metres, not the one nearest in observation units."""
    from edsac_envs.core import VEHICLE_SCALE

    space = set_space(n_max=3, d1=6, d2=1)
    scale = th.as_tensor(VEHICLE_SCALE)
    phys = th.tensor([[[30.0, 0.0, 0.0, 0.0, 4.5, 1.8], [5.0, 3.75, 0.0, 0.0, 4.5, 1.8], [0.0] * 6]])
    obs = {"vehicles": phys / scale, "mask": th.tensor([[1.0, 1.0, 0.0]]), "ego": th.zeros(1, 1)}
    th.manual_seed(0)
    esc = ESCExtractor(space, nearest_k=1, row_scale=VEHICLE_SCALE)
    with th.no_grad():
        out = esc(obs)[0, :-1]
        assert th.allclose(out, esc.h(obs["vehicles"][0, 1]))  # the 6.2 m neighbour, not the 30 m leader
        th.manual_seed(0)
        raw = ESCExtractor(space, nearest_k=1)(obs)[0, :-1]
    assert th.allclose(raw, esc.h(obs["vehicles"][0, 0]))  # without the divisors the raw-unit order wins


def test_injectivity_warning_fires_once_per_configuration():
    space = set_space(n_max=7, d1=5, d2=2)  # a shape no other test uses: the warning registry is per process
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(3):
            ESCExtractor(space, encoding_dim=10, net_arch=(4,))
        ESCExtractor(space, net_arch=(4,))  # default 7*5+1 = 36: no warning
        ESCExtractor(space, encoding_dim=36, net_arch=(4,))
    found = [w for w in caught if issubclass(w.category, InjectivityWarning)]
    assert len(found) == 1
    assert "36" in str(found[0].message) and "Lemma 1" in str(found[0].message)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ESCExtractor(space, encoding_dim=16, net_arch=(4,), nearest_k=3)  # bound 3*5+1 = 16: fine
        ESCExtractor(space, encoding_dim=15, net_arch=(4,), nearest_k=3)  # below: new configuration, warns
    assert len([w for w in caught if issubclass(w.category, InjectivityWarning)]) == 1


def test_default_encoding_dim_is_the_papers():
    extractor = ESCExtractor(set_space(n_max=20, d1=6, d2=20))
    assert extractor.encoding_dim == 121 and extractor.features_dim == 141
    linears = [m for m in extractor.h if isinstance(m, nn.Linear)]
    assert PAPER_NET_ARCH == (128,) * 5  # paper Sec. V: 5 hidden layers of 128 units
    assert [m.out_features for m in linears] == [*PAPER_NET_ARCH, 121]
    assert sum(isinstance(m, nn.GELU) for m in extractor.h) == 5


def test_custom_keys():
    keys = ("cars", "valid", "me")
    space = set_space(keys=keys)
    obs = random_batch(th.Generator().manual_seed(6))
    renamed = dict(zip(keys, (obs["vehicles"], obs["mask"], obs["ego"]), strict=True))
    th.manual_seed(0)
    esc = ESCExtractor(space, net_arch=(8,), vehicles_key="cars", mask_key="valid", ego_key="me")
    th.manual_seed(0)
    ref = ESCExtractor(set_space(), net_arch=(8,))
    with th.no_grad():
        assert th.equal(esc(renamed), ref(obs))
    fp = FixedPermutationExtractor(space, vehicles_key="cars", mask_key="valid", ego_key="me")
    assert th.equal(fp(renamed), FixedPermutationExtractor(set_space())(obs))


@pytest.mark.parametrize("cls", [ESCExtractor, FixedPermutationExtractor])
@pytest.mark.parametrize(
    ("space", "match"),
    [
        (spaces.Box(-1, 1, (6, 4)), "Dict"),
        (spaces.Dict({"vehicles": spaces.Box(-1, 1, (6, 4)), "ego": spaces.Box(-1, 1, (3,))}), "'mask'"),
        (
            dict_space((24,), (6,)),
            r"'vehicles'.*rank 2.*\(24,\)",
        ),
        (
            dict_space((6, 4), (5,)),
            r"'mask'.*\(5,\).*\(6,\)",
        ),
        (
            spaces.Dict({"vehicles": spaces.Box(-1, 1, (6, 4)), "mask": spaces.Box(0, 1, (6,)), "ego": spaces.Discrete(3)}),
            "'ego'.*Box",
        ),
        (
            spaces.Dict(
                {
                    "vehicles": spaces.Box(-1, 1, (6, 4)),
                    "mask": spaces.Box(0, 1, (6,)),
                    "ego": spaces.Box(-1, 1, (3,)),
                    "extra": spaces.Box(-1, 1, (2,)),
                }
            ),
            "'extra'",
        ),
    ],
)
def test_bad_spaces_raise_clear_errors(cls, space, match):
    with pytest.raises(ValueError, match=match):
        cls(space)


def test_bad_arguments_raise():
    space = set_space()
    with pytest.raises(ValueError, match="pooling"):
        ESCExtractor(space, pooling="attention")
    with pytest.raises(ValueError, match="nearest_k"):
        ESCExtractor(space, nearest_k=0)
    with pytest.raises(ValueError, match="distance_columns"):
        ESCExtractor(space, distance_columns=(0, 4))
    with pytest.raises(ValueError, match="k must be"):
        FixedPermutationExtractor(space, k=0)
    with pytest.raises(ValueError, match="virtual_vehicle"):
        FixedPermutationExtractor(space, virtual_vehicle=[1.0, 2.0])
    with pytest.raises(ValueError, match="must differ"):
        check_set_space(space, "vehicles", "vehicles", "ego")


@pytest.mark.parametrize(
    ("cls", "kwargs"), [(ESCExtractor, {"net_arch": (8,), "nearest_k": 3}), (FixedPermutationExtractor, {"k": 3})]
)
def test_ties_in_distance_are_broken_permutation_invariantly(cls, kwargs):
    # Six real rows at distance 5 (the k = 3 cut falls inside the tie), two duplicates, plus padding.
    th.manual_seed(0)
    rows = [[3.0, 4.0, 1.0], [4.0, 3.0, 1.0], [-3.0, 4.0, 2.0], [5.0, 0.0, 0.0], [0.0, -5.0, 1.0], [3.0, 4.0, 1.0]]
    vehicles = th.zeros(1, 8, 3)
    vehicles[0, :6] = th.tensor(rows)
    obs = {"vehicles": vehicles, "mask": th.tensor([[1.0] * 6 + [0.0] * 2]), "ego": th.zeros(1, 2)}
    extractor = cls(set_space(n_max=8, d1=3, d2=2), **kwargs)
    gen = th.Generator().manual_seed(7)
    with th.no_grad():
        ref = extractor(obs)
        for _ in range(10):
            assert th.equal(extractor(shuffle_rows(obs, gen)), ref)
    if cls is FixedPermutationExtractor:  # lexicographic by column 0 among equal distances
        assert th.equal(ref[0, :9], th.tensor([-3.0, 4.0, 2.0, 0.0, -5.0, 1.0, 3.0, 4.0, 1.0]))
