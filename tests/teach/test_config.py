import pytest

from teach.config import load_config
from teach.errors import ConfigError


def test_defaults_are_the_papers_values():
    params = load_config().pipeline
    assert params.object_pois.epsilon == 0.02 and params.object_pois.min_pts == 2
    assert params.hand_pois.epsilons[0] == 0.010 and params.hand_pois.epsilons[-1] == 0.030
    assert len(params.hand_pois.epsilons) == 11 and params.hand_pois.min_pts == 10
    assert (params.hand_pois.second_epsilon, params.hand_pois.second_min_pts) == (0.02, 2)
    assert (params.t_limit, params.d_limit, params.k_d) == (0.5, 0.055, 3.0)
    assert params.k_f == params.k_g == 0.30


def test_set_overrides_one_key():
    assert load_config(overrides=["pipeline.d_limit=0.06"]).pipeline.d_limit == 0.06


def test_unknown_key_is_named(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text("[pipeline]\nd_limt = 0.06\n")
    with pytest.raises(ConfigError, match=r"pipeline\.d_limt"):
        load_config(path)


def test_unknown_override_is_named():
    with pytest.raises(ConfigError, match=r"pipeline\.object_pois\.eps"):
        load_config(overrides=["pipeline.object_pois.eps=0.1"])


def test_wrong_type_is_named():
    with pytest.raises(ConfigError, match=r"pipeline\.hand_pois\.min_pts"):
        load_config(overrides=["pipeline.hand_pois.min_pts=2.5"])


def test_invalid_value_is_refused():
    with pytest.raises(ConfigError, match="k_f"):
        load_config(overrides=["pipeline.k_f=0.9"])
