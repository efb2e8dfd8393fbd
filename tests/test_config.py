"""The config dataclasses are the schema (vista.config.to_config converts, Hydra's ConfigStore holds
their defaults); YAML holds presets and overrides. Bad input names the key; every preset composes
to a valid typed config; no YAML that starts from a schema writes one of its defaults again."""

from __future__ import annotations

import dataclasses
import math
import pathlib

import pytest
from omegaconf import OmegaConf

from vista.config import ConfigError, defaults_of, to_config
from vista.explore.config import EpisodeConfig
from vista.online.config import MapConfig
from vista.plan.baselines import RTGuideConfig
from vista.plan.config import VistaPlannerConfig
from vista.splat.streaming import StreamingConfig
from vista.splat.trainer import TrainConfig
from vista.study.configs import compose, config_dir, group_options, register_schemas, schema_nodes, schemas
from vista.study.explore import episode_config

CONFIGS = pathlib.Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize("values, message", [
    ({"vox": 0.1}, r"^map: unknown keys map\.vox; MapConfig has \['extent'"),
    ({"voxel_size": "0.1"}, r"^map\.voxel_size: expected a number, got '0\.1' \(str\)$"),
    ({"voxel_size": True}, r"^map\.voxel_size: expected a number, got True \(bool\)$"),
    ({"pixel_stride": 2.0}, r"^map\.pixel_stride: expected an int, got 2\.0 \(float\)$"),
    ({"pixel_stride": None}, r"^map\.pixel_stride: expected an int, got null$"),
    ({"extent": [10.0, 10.0]}, r"^map\.extent: expected 3 values .*got 2: \[10\.0, 10\.0\]$"),
    ({"extent": [10.0, "wide", 2.4]}, r"^map\.extent\[1\]: expected a number, got 'wide' \(str\)$"),
    ({"extent": 10.0}, r"^map\.extent: expected a list"),
    ({"far": "far"}, r"^map\.far: expected a number or null, got 'far' \(str\)$"),
    ({"min_opacity": 1.5}, r"^map\.min_opacity: expected a value in \[0, 1\), got 1\.5$"),  # the class's own check
])
def test_bad_values_name_the_key_and_what_was_expected(values, message):
    with pytest.raises(ConfigError, match=message):
        to_config(MapConfig, values, "map")
    assert issubclass(ConfigError, ValueError)


def test_nested_keys_are_named_by_their_full_path():
    with pytest.raises(ConfigError, match=r"^plan\.gmm: unknown keys plan\.gmm\.component; GMMConfig has"):
        to_config(VistaPlannerConfig, {"gmm": {"component": 3}}, "plan")
    with pytest.raises(ConfigError, match=r"^plan\.gmm\.bic_range: expected a list"):
        to_config(VistaPlannerConfig, {"gmm": {"bic_range": 3}}, "plan")
    with pytest.raises(ConfigError, match=r"^plan\.score\.beta: expected a decay in \(0, 1\], got 1\.5$"):
        to_config(VistaPlannerConfig, {"score": {"beta": 1.5}}, "plan")
    with pytest.raises(ConfigError, match=r"^plan\.score: expected a mapping of ScoreConfig fields, got 3 \(int\)$"):
        to_config(VistaPlannerConfig, {"score": 3}, "plan")
    with pytest.raises(ConfigError, match=r"^splat\.streaming\.train\.strategy\.refine_every: expected an int"):
        to_config(StreamingConfig, {"train": {"strategy": {"refine_every": "often"}}}, "splat.streaming")
    with pytest.raises(ConfigError, match=r"^sim: unknown keys sim\.budjet;"):  # the episode's groups sit at the root
        episode_config({"sim": {"budjet": 5.0}})


def test_conversion_types_and_defaults():
    cfg = to_config(MapConfig, OmegaConf.create({"extent": [8, 8, 2], "voxel_size": 1, "far": None}))
    assert cfg == MapConfig(voxel_size=1.0, extent=(8.0, 8.0, 2.0), far=None)
    assert isinstance(cfg.extent, tuple) and all(type(v) is float for v in cfg.extent) and type(cfg.voxel_size) is float
    assert to_config(MapConfig) == to_config(MapConfig, {}) == MapConfig() and to_config(MapConfig, cfg) is cfg
    # A mapping for a nested config changes that field's default, not the nested class's defaults:
    # StreamingConfig.train defaults to the online schedule (no opacity reset, refinement from 100).
    online = StreamingConfig().train
    assert online.strategy.reset_every == 0 and TrainConfig().strategy.reset_every == 3000
    streaming = to_config(StreamingConfig, {"train": {"sh_degree": 0}})
    assert streaming.train == dataclasses.replace(online, sh_degree=0)
    assert to_config(TrainConfig, {"scene_box": [[0, 0, 0], [1, 2, 3]]}).scene_box == ((0.0, 0.0, 0.0), (1.0, 2.0, 3.0))
    assert to_config(RTGuideConfig, {"gmm": {"bic_range": [1, 6]}}).gmm.bic_range == (1, 6)


def test_defaults_of_is_plain_data_that_converts_back():
    for name, cls in schemas().items():
        plain = defaults_of(cls)
        assert OmegaConf.to_container(OmegaConf.create(plain)) == plain, name
        assert to_config(cls, plain, name) == cls(), name
    assert defaults_of(MapConfig)["extent"] == [10.0, 10.0, 2.4]
    assert defaults_of(StreamingConfig)["train"]["strategy"]["refine_stop"] is None


def test_groups_compose_to_the_dataclass_defaults():
    register_schemas()
    replay = OmegaConf.to_container(compose("replay", ["bag=x.mcap"], hydra_config=False), resolve=True)
    assert to_config(MapConfig, {k: v for k, v in replay["map"].items() if k != "update_every"}) \
        == MapConfig(max_cameras=20)  # replay.yaml's own change
    assert to_config(TrainConfig, replay["splat"]["train"]) == TrainConfig()
    assert to_config(StreamingConfig, replay["splat"]["streaming"]) == StreamingConfig()
    planner = {k: v for k, v in replay["planner"].items() if k != "enabled"}
    assert to_config(VistaPlannerConfig, planner) == VistaPlannerConfig()
    # A command-line override of a key no YAML writes works as before (the schema holds the key).
    cfg = compose("replay", ["bag=x.mcap", "map.max_directions=96", "splat.train.strategy.near=0.05"],
                  hydra_config=False)
    assert cfg.map.max_directions == 96 and cfg.splat.train.strategy.near == 0.05


def _typed_explore(cfg):
    from vista.plan.baselines import FrontierPlannerConfig, RandomPlannerConfig, SemanticPlannerConfig
    from vista.study.methods import method_configs

    episode = episode_config(cfg)
    types = {"vista": VistaPlannerConfig, "rtguide": RTGuideConfig, "semantic": SemanticPlannerConfig,
             "frontier": FrontierPlannerConfig, "random": RandomPlannerConfig}
    methods = {}
    for name, node in method_configs(cfg.method).items():
        params = {k: v for k, v in OmegaConf.to_container(node, resolve=True).items() if k != "_target_"}
        methods[name] = to_config(types[name], params, f"method.{name}")
    return episode, methods


@pytest.mark.parametrize("preset", [None, *group_options("explore/preset")])
def test_every_explore_preset_composes_to_typed_configs(preset):
    from vista.study.explore import compose as compose_explore

    cfg = compose_explore([] if preset is None else [f"+preset={preset}"])
    episode, methods = _typed_explore(cfg)
    assert sorted(methods) == ["frontier", "random", "rtguide", "semantic", "vista"]
    assert episode.detect.threshold == 0.65 and episode.streaming.iterations_per_frame == 0
    # the shared planning map is the planners' map, the same in every method
    assert len({m.map for m in methods.values()}) == 1
    expected = {None: (64, 30.0), "tiny": (16, 5.0), "paper": (256, 60.0)}.get(preset)
    if expected is not None:
        assert (methods["vista"].trajectories.count, episode.sim.budget) == expected
        assert methods["rtguide"].count == expected[0] and methods["rtguide"].gmm == methods["vista"].gmm


@pytest.mark.parametrize("overrides", [[], ["encoder=clip", "encoder.path=/w"], ["robot=mavlink"], ["robot=spot"],
                                       ["perception=oracle_map"], ["scene=easy"]])
def test_explore_group_options_compose_to_typed_configs(overrides):
    from vista.study.explore import compose as compose_explore

    episode, _ = _typed_explore(compose_explore(["+preset=tiny", *overrides]))
    assert isinstance(episode, EpisodeConfig)


@pytest.mark.parametrize("preset", [None, *group_options("preset")])
def test_every_nbv_preset_composes_to_typed_configs(preset):
    cfg = compose("nbv", [] if preset is None else [f"+preset={preset}"], hydra_config=False)
    train = to_config(TrainConfig, cfg.splat.train, "splat.train")
    to_config(StreamingConfig, cfg.splat.streaming, "splat.streaming")
    sh = {None: 1, "tiny": 0, "paper": 3, "long": 3}[preset]
    assert train.sh_degree == sh and train.lr_means == TrainConfig().lr_means


@pytest.mark.parametrize("values, message", [
    ({"name": "sim", "stpe": 0.1}, r"^robot: unknown keys robot\.stpe; SimRobotConfig has \['gain', 'step'"),
    ({"name": "sim", "step": 0.0}, r"^robot\.step: expected a positive number of seconds, got 0\.0$"),
    ({"name": "sim", "gain": "2"}, r"^robot\.gain: expected a number, got '2' \(str\)$"),
    ({"name": "mavlink", "bridge": {"rate_hz": "fast"}}, r"^robot\.bridge\.rate_hz: expected a number, got 'fast'"),
    ({"name": "mavlink", "bridge": {"altitude": "high"}}, r"^robot\.bridge\.altitude: expected a number or null"),
    ({"name": "mavlink", "vehicle": {"max_sped": 1.0}}, r"^robot\.vehicle: unknown keys robot\.vehicle\.max_sped;"),
    ({"name": "mavlink", "arm": "yes"}, r"^robot\.arm: expected true or false, got 'yes' \(str\)$"),
    ({"name": "spot", "client": "ros"}, r"^robot\.client: expected one of \['simulated', 'bosdyn'\], got 'ros'"),
    ({"name": "spot", "simulated": {"step": -1.0}}, r"^robot\.simulated\.step: expected a positive number, got -1\.0$"),
    ({"name": "spot", "end_slack": None}, r"^robot\.end_slack: expected a number, got null$"),
    ({"name": "boat"}, r"^robot\.name: expected one of \['sim', 'mavlink', 'spot'\], got 'boat'$"),
])
def test_bad_robot_values_name_the_key(values, message):
    from vista.robot import make_robot

    with pytest.raises(ConfigError, match=message):  # before any robot starts (no scene needed)
        make_robot(values, start=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("name", ["sim", "mavlink", "spot"])
def test_robot_options_compose_to_their_schemas(name):
    """configs/robot/<name>.yaml is `name` plus its schema's fields; the YAML changes only what it
    writes (mavlink: the fake vehicle on loopback, the caller's altitude)."""
    from vista.robot.factory import ROBOT_CONFIGS
    from vista.robot.px4 import OffboardBridge
    from vista.study.explore import compose as compose_explore

    robot = OmegaConf.to_container(compose_explore([f"robot={name}"]).robot, resolve=True)
    assert robot.pop("name") == name
    typed = to_config(ROBOT_CONFIGS[name], robot, "robot")
    assert defaults_of(ROBOT_CONFIGS[name]).keys() == robot.keys()
    changed = {key for key, value in robot.items() if value != defaults_of(ROBOT_CONFIGS[name])[key]}
    if name == "mavlink":
        assert changed == {"arm", "bridge", "vehicle"} and typed.arm is typed.fake_vehicle is True  # arm: ${.fake_vehicle}
        assert {k: v for k, v in robot["bridge"].items() if v != defaults_of(type(typed.bridge))[k]} \
            == {"url": "udpin:127.0.0.1:0", "altitude": None, "lookahead": 0.5}
        # null altitude is the caller's height: make_robot fills it in; the bridge itself needs metres
        with pytest.raises(ValueError, match=r"^bridge\.altitude: expected metres; null"):
            OffboardBridge(typed.bridge)
    else:
        assert changed == set() and typed == ROBOT_CONFIGS[name]()


def test_the_episode_values_have_one_source():
    """perception, text_cache, detect_band and planning.margin come from EpisodeConfig's defaults
    (schema/episode) at the explore config's keys; episode_config picks them back."""
    from vista.study.configs import EPISODE_KEYS, EPISODE_OWN
    from vista.study.explore import compose as compose_explore

    cfg = compose_explore()
    defaults = EpisodeConfig()
    assert (cfg.perception, cfg.text_cache, list(cfg.detect_band), cfg.planning.margin) == \
        (defaults.perception, defaults.text_cache, list(defaults.detect_band), defaults.planning_margin)
    assert set(EPISODE_OWN) <= {f.name for f in dataclasses.fields(EpisodeConfig)} and set(EPISODE_KEYS) <= set(EPISODE_OWN) | {"streaming"}
    episode = episode_config(compose_explore(["planning.margin=0.3", "detect_band=[0.2,2.0]", "perception=oracle_map"]))
    assert (episode.planning_margin, episode.detect_band, episode.perception) == (0.3, (0.2, 2.0), "oracle_map")
    assert episode_config({}) == EpisodeConfig() and episode_config({"planning": {"margin": 1}}).planning_margin == 1.0
    with pytest.raises(ConfigError, match=r"^planning_margin: expected a number, got 'wide' \(str\)$"):
        episode_config({"planning": {"margin": "wide"}})
    with pytest.raises(ConfigError, match=r"^splat: expected a mapping, got 3$"):
        episode_config({"splat": 3})
    with pytest.raises(ConfigError, match=r"^config: expected a mapping"):
        episode_config([1, 2])
    with pytest.raises(ConfigError, match=r"^detect_band: expected 2 values"):
        episode_config({"detect_band": [0.1]})


def _leaves(node, path=""):
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, f"{path}.{key}" if path else str(key))
    else:
        yield path, node


def _lookup(tree, path):
    for key in path.split("."):
        if not isinstance(tree, dict) or key not in tree:
            return KeyError
        tree = tree[key]
    return tree


def test_no_yaml_restates_a_default_of_the_schema_it_starts_from():
    """A YAML whose defaults list names `/schema/<name>@<package>` writes no leaf equal to that
    schema's default (a preset that only restates a default is a second source of it)."""
    register_schemas()
    found = 0
    for path in sorted(CONFIGS.rglob("*.yaml")):
        raw = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
        for entry in raw.get("defaults", []) or []:
            if not isinstance(entry, str) or not entry.startswith("/schema/"):
                continue
            name, _, package = entry[len("/schema/"):].partition("@")
            found += 1
            defaults = schema_nodes()[name]
            body = raw if package == "_here_" else _lookup(raw, package)
            if body is KeyError:
                continue
            for key, value in _leaves({k: v for k, v in body.items() if k != "defaults"}):
                if isinstance(value, str) and "${" in value:
                    continue
                default = _lookup(defaults, key)
                assert default is KeyError or not (value == default or (isinstance(value, float) and isinstance(
                    default, float) and math.isclose(value, default))), \
                    f"{path.relative_to(CONFIGS)}: {package}.{key} = {value!r} is {name}'s default"
    assert found >= 23 and config_dir() == CONFIGS
