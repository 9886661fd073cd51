"""rl-zoo3's hyperparameter files, read as the project's experiment config (plain data only).

``two-link-arm train --config agents/configs/zoo/ppo.yml`` trains what ``python -m
rl_zoo3.train`` trains from the same file: :func:`project_body` turns the zoo's env section into
the project's (its :data:`WRAPPER_NAME` entry into ``features`` and ``shaping``, its
``policy_kwargs`` string into data, read with :mod:`ast` and never evaluated), which
:mod:`agents.rl.config` then validates. :func:`read_zoo_yaml` reads the ``config.yml`` and
``args.yml`` the zoo writes into a run folder.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path
from typing import Any, Final

import yaml

from agents.policy.activations import BY_TORCH_CLASS

ZOO_CONFIG: Final = Path(str(files("agents") / "configs" / "zoo" / "ppo.yml"))
"""rl-zoo3 hyperparameter file for PPO on ``TwoLinkArm-v0`` (``--conf-file``)."""
ZOO_SAC_CONFIG: Final = Path(str(files("agents") / "configs" / "zoo" / "sac.yml"))
"""rl-zoo3 hyperparameter file for SAC on ``TwoLinkArm-v0``."""

ZOO_NOISE_KINDS: Final = {"normal": "normal", "ornstein-uhlenbeck": "ornstein_uhlenbeck"}
"""rl-zoo3's ``noise_type`` values and the project's ``action_noise`` kinds."""

WRAPPER_NAME: Final = "agents.rl.zoo.TrainingEnvWrapper"
"""How the zoo file names :class:`agents.rl.zoo.TrainingEnvWrapper` under ``env_wrapper``."""


def read_zoo_yaml(path: str | Path) -> Any:
    """Read a ``config.yml`` or ``args.yml`` that rl-zoo3 wrote into a run folder.

    The zoo writes these mappings as ``!!python/object/apply:collections.OrderedDict`` (a list
    of key-value pairs), which PyYAML's safe loader refuses. This reader accepts that one tag,
    as a plain ``dict``, and nothing else that the safe loader does not.

    Raises:
        FileNotFoundError: If ``path`` does not exist.
        ValueError: If the file is not valid YAML or holds another Python tag.
    """

    class ZooLoader(yaml.SafeLoader):
        """The safe loader plus the zoo's ``OrderedDict`` tag."""

    def ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[Any, Any]:
        if not isinstance(node, yaml.SequenceNode) or len(node.value) != 1:
            problem = "expected an OrderedDict written as [[key, value], ...]"
            raise yaml.constructor.ConstructorError(None, None, problem, node.start_mark)
        pairs = loader.construct_sequence(node.value[0], deep=True)
        return {key: value for key, value in pairs}

    ZooLoader.add_constructor(
        "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered_dict
    )
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"rl-zoo3 file not found: {str(path)!r}")
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=ZooLoader)
    except yaml.YAMLError as exc:
        raise ValueError(f"cannot read rl-zoo3 file {str(path)!r}: {exc}") from None


def wrapper_sections(value: Any, where: str) -> tuple[Any, Any]:
    """The ``features`` and ``shaping`` mappings of a zoo ``env_wrapper`` entry, as written.

    ``None`` for a section the entry leaves out (no wrapper: neither).

    Raises:
        ValueError: For another wrapper than :data:`WRAPPER_NAME`, or an unknown keyword of it.
    """
    if value is None:
        return None, None
    entries = value if isinstance(value, list) else [value]
    found: list[Mapping[str, Any]] = []
    for entry in entries:
        name, kwargs = (
            next(iter(entry.items()))
            if isinstance(entry, Mapping) and len(entry) == 1
            else (entry, {})
        )
        if name != WRAPPER_NAME:
            raise ValueError(
                f"{where}: env_wrapper {name!r} is not {WRAPPER_NAME}; an agent of this "
                "project applies only that wrapper's features and action scale"
            )
        found.append(kwargs or {})
    if len(found) > 1:
        raise ValueError(f"{where}: env_wrapper names {WRAPPER_NAME} {len(found)} times")
    if not found:
        return None, None
    kwargs = dict(found[0])
    unknown = sorted(set(kwargs) - {"features", "shaping"})
    if unknown:
        raise ValueError(f"{where}: unknown {WRAPPER_NAME} keyword(s) {unknown}")
    return kwargs.get("features"), kwargs.get("shaping")


ZOO_ONLY_KEYS: Final = (
    "env_wrapper",
    "callback",
    "vec_env_wrapper",
    "frame_stack",
    "noise_type",
    "noise_std",
)
"""Keys of a zoo hyperparameter file that the project's own config does not have."""


def is_zoo_body(body: Any) -> bool:
    """Whether an env section is written in rl-zoo3's form (a wrapper, a string policy_kwargs).

    Also a zoo noise key (``noise_type``).
    """
    return isinstance(body, Mapping) and (
        any(k in body for k in ZOO_ONLY_KEYS) or isinstance(body.get("policy_kwargs"), str)
    )


def _literal(node: Any, where: str) -> Any:
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
        if node.value.id == "nn" and node.attr in BY_TORCH_CLASS:  # torch.nn.<Activation>
            return BY_TORCH_CLASS[node.attr].name
        raise ValueError(f"{where}: unsupported name {ast.unparse(node)!r}")
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args:
            raise ValueError(f"{where}: dict(...) takes keywords only")
        return {kw.arg: _literal(kw.value, where) for kw in node.keywords}
    if isinstance(node, ast.Dict):
        pairs = zip(node.keys, node.values, strict=True)
        return {_literal(k, where): _literal(v, where) for k, v in pairs}
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, where) for e in node.elts]
    try:
        return ast.literal_eval(node)
    except ValueError:
        raise ValueError(f"{where}: unsupported expression {ast.unparse(node)!r}") from None


def parse_policy_kwargs(text: str, where: str = "policy_kwargs") -> dict[str, Any]:
    """The zoo's ``policy_kwargs`` string as plain data, without evaluating it.

    ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"`` gives ``{"net_arch": [64, 64],
    "activation_fn": "tanh"}``: literals, ``dict(...)`` and ``nn.<Activation>`` only.

    Raises:
        ValueError: For any other expression (named in the message).
    """
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{where}: not an expression: {exc.msg}") from None
    value = _literal(tree.body, where)
    if not isinstance(value, dict):
        raise ValueError(f"{where}: expected dict(...) or {{...}}, got {text!r}")
    return value


def _off_policy_values(body: Mapping[str, Any], out: dict[str, Any], where: str) -> None:
    """The zoo's spellings of SAC's and TD3's values as the project's data, in ``out``."""
    ent = body.get("ent_coef")
    if isinstance(ent, str) and ent.startswith("auto"):
        if ent == "auto":
            out["ent_coef"] = "auto"
        else:
            try:
                out["ent_coef"] = {"kind": "auto", "init": float(ent.split("_", 1)[1])}
            except (IndexError, ValueError):
                message = f"{where}.ent_coef: expected 'auto' or 'auto_X', got {ent!r}"
                raise ValueError(message) from None
    freq = body.get("train_freq")
    if isinstance(freq, list | tuple) and len(freq) == 2:
        out["train_freq"] = {"frequency": freq[0], "unit": freq[1]}
    if body.get("noise_type") is not None:
        kind = ZOO_NOISE_KINDS.get(str(body["noise_type"]).strip())
        if kind is None:
            raise ValueError(
                f"{where}.noise_type: {body['noise_type']!r} is not one of {list(ZOO_NOISE_KINDS)}"
            )
        out["action_noise"] = {"kind": kind, "sigma": body.get("noise_std", 0.0)}


def project_body(body: Mapping[str, Any], where: str, algo: str | None = None) -> dict[str, Any]:
    """A zoo env section as the project's: what ``two-link-arm train --config ZOO_FILE`` trains.

    ``env_wrapper`` (only :class:`~agents.rl.zoo.TrainingEnvWrapper`) becomes ``features`` and
    ``shaping`` (checked afterwards with the rest of the body), a
    string ``policy_kwargs`` is read as data (:func:`parse_policy_kwargs`), ``normalize: true``
    is the default normalization, and ``env_kwargs`` stay the env's keywords (no scenario). The
    zoo's evaluation and checkpoints are command-line options there, so ``eval`` and
    ``checkpoint_freq`` keep the project's defaults. The zoo names the algorithm on its command
    line (``--algo sac``), not in the file: ``algo`` (the file's stem when it is an algorithm's
    name, ``sac.yml``) becomes the body's ``algo``. SAC's and TD3's zoo spellings are read as
    data: ``ent_coef: auto_0.1`` as ``{kind: auto, init: 0.1}``, ``train_freq: [1, episode]``
    as ``{frequency: 1, unit: episode}``, ``noise_type``/``noise_std`` as ``action_noise``.

    Raises:
        ValueError: For a wrapper, callback or frame stacking that the project's trainer does
            not apply, or a noise type it does not know.
    """
    out = {k: v for k, v in body.items() if k not in ZOO_ONLY_KEYS}
    if algo is not None and "algo" not in out:
        out["algo"] = algo
    _off_policy_values(body, out, where)
    for key in ("callback", "vec_env_wrapper", "frame_stack"):
        if body.get(key) is not None:
            raise ValueError(
                f"{where}: {key} {body[key]!r} has no counterpart in two-link-arm train (its own "
                "callback evaluates and checkpoints); run this file with python -m rl_zoo3.train"
            )
    features, shaping = wrapper_sections(body.get("env_wrapper"), where)
    if features is not None:
        out["features"] = features
    if shaping is not None:
        out["shaping"] = shaping
    if isinstance(body.get("policy_kwargs"), str):
        out["policy_kwargs"] = parse_policy_kwargs(body["policy_kwargs"], f"{where}.policy_kwargs")
    normalize = body.get("normalize")
    if isinstance(normalize, str):
        try:
            normalize = ast.literal_eval(normalize)
        except (ValueError, SyntaxError):
            raise ValueError(f"{where}.normalize: not a literal mapping: {normalize!r}") from None
    if normalize is True:
        out["normalize"] = {}
    elif normalize is False:
        out["normalize"] = {"norm_obs": False, "norm_reward": False}
    elif normalize is not None:
        out["normalize"] = {k: v for k, v in dict(normalize).items() if k != "gamma"}
    out.setdefault("scenario", None)
    return out


__all__ = [
    "WRAPPER_NAME",
    "ZOO_CONFIG",
    "ZOO_NOISE_KINDS",
    "ZOO_ONLY_KEYS",
    "ZOO_SAC_CONFIG",
    "is_zoo_body",
    "parse_policy_kwargs",
    "project_body",
    "read_zoo_yaml",
    "wrapper_sections",
]
