"""Self-contained model checkpoints (SPEC §5, §9): atomic writes, ``weights_only=True`` loads.

File content (a plain dict, nothing pickled beyond tensors and Python scalars/containers)::

    {"format": "neuroplan-checkpoint", "schema_version": 2, "kind": "fm" | "im" | "tm" | ...,
     "model_cfg": {...},           # plain dict (e.g. config.to_dict(FMConfig)); rebuilds the model
     "state_dict": {name: Tensor}, # weights AND normalisation buffers
     "extra": {...},               # epoch, val_loss, anything plain
     "torch_version": str,
     "sha256": str}                # of kind, model_cfg, extra and every tensor (:func:`content_sha256`)

The checksum is verified on every read: torch's archive has no integrity check of its own, so
flipped bytes inside a tensor would otherwise load and plan silently. Schema 1 had no checksum.

Models are rebuilt from ``model_cfg`` by a builder: ``"fm"`` and ``"im"`` are built in; any other
kind (the trajectory model) passes ``build=`` to :func:`load_checkpoint`.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from neuroplan.artifacts import atomic_write
from neuroplan.config import FMConfig, IMConfig, build, to_dict
from neuroplan.errors import ArtifactError, ConfigError

SCHEMA_VERSION = 2  # 2: the content checksum ("sha256")
FORMAT = "neuroplan-checkpoint"
Builder = Callable[[dict], nn.Module]


def _build_fm(cfg: dict) -> nn.Module:
    from neuroplan.models.fm import ForwardModel

    return ForwardModel(build(FMConfig, cfg, "fm"))


def _build_im(cfg: dict) -> nn.Module:
    from neuroplan.models.im import InverseModel

    return InverseModel(build(IMConfig, cfg, "im"))


BUILDERS: dict[str, Builder] = {"fm": _build_fm, "im": _build_im}


def first_difference(stored: Any, expected: Any, prefix: str = "") -> str | None:
    """Dotted key of the first place ``expected`` differs from ``stored`` (None: equal where expected)."""
    if isinstance(expected, dict) and isinstance(stored, dict):
        for key in expected:
            path = f"{prefix}.{key}" if prefix else str(key)
            if key not in stored:
                return path
            diff = first_difference(stored[key], expected[key], path)
            if diff is not None:
                return diff
        return None
    return None if stored == expected else (prefix or "<root>")


def _reason(exc: BaseException) -> str:
    """One short line from a (possibly multi-line) library exception."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    # torch's weights_only failures put the useful part on an "... error:" line, not the first one
    picked = next((ln for ln in lines if "error:" in ln.lower()), lines[0] if lines else type(exc).__name__)
    return picked[:200]


def _lookup(d: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        d = d.get(part, "<missing>") if isinstance(d, dict) else "<missing>"
    return d


def content_sha256(kind: str, model_cfg: Any, extra: Any, state_dict: Mapping[str, torch.Tensor]) -> str:
    """Hex SHA-256 of what a checkpoint holds: kind, configs and every tensor's name, dtype, shape, bytes.

    Computed from the content, not the file, so it is stored inside the file it checks.
    """
    digest = hashlib.sha256()
    digest.update(json.dumps([kind, model_cfg, extra], sort_keys=True, default=str).encode())
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous().reshape(-1)  # 1-D: a 0-d view cannot change dtype
        digest.update(f"\0{name}\0{t.dtype}\0{tuple(t.shape)}\0".encode())
        digest.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return digest.hexdigest()


def save_checkpoint(
    path: str | Path, model: nn.Module, kind: str, model_cfg: Mapping[str, Any], extra: Mapping[str, Any]
) -> Path:
    """Write ``model`` atomically to ``path`` (temp file in the same directory, then ``os.replace``).

    ``model_cfg`` may be a plain dict or a config dataclass (stored as a plain dict either way).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "kind": kind,
        "model_cfg": to_dict(model_cfg),
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "extra": to_dict(dict(extra)),
        "torch_version": str(torch.__version__),  # TorchVersion is not weights_only-safe
    }
    payload["sha256"] = content_sha256(kind, payload["model_cfg"], payload["extra"], payload["state_dict"])
    # Serialised in memory: saved to a file, torch names the archive's records after it, and the temp
    # file's name is random, so the same weights would give different bytes on every run (and DVC
    # would retrain everything downstream of a rerun that changed nothing).
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return atomic_write(path, lambda tmp: tmp.write_bytes(buffer.getvalue()))


def read_checkpoint(path: str | Path) -> dict:
    """The raw checkpoint dict, validated for format; every problem is a one-line ArtifactError."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: checkpoint not found; run the training stage first")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ArtifactError(
            # torch's own message for a non-checkpoint file is a multi-line bug-report request.
            f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}); retrain to rewrite it"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ArtifactError(f"{path}: not a neuroplan checkpoint; retrain to rewrite it")
    if payload.get("schema_version") != SCHEMA_VERSION:
        raise ArtifactError(
            f"{path}: checkpoint schema_version {payload.get('schema_version')!r}, this code reads "
            f"{SCHEMA_VERSION}; retrain to rewrite it"
        )
    missing = [k for k in ("kind", "model_cfg", "state_dict", "extra", "sha256") if k not in payload]
    if missing:
        raise ArtifactError(f"{path}: checkpoint lacks {missing[0]!r}; retrain to rewrite it")
    try:
        actual = content_sha256(*(payload[k] for k in ("kind", "model_cfg", "extra", "state_dict")))
    except (AttributeError, TypeError, RuntimeError) as exc:  # a state_dict that holds no tensors
        raise ArtifactError(f"{path}: corrupt checkpoint ({_reason(exc)}); retrain to rewrite it") from None
    if actual != payload["sha256"]:
        raise ArtifactError(
            f"{path}: checkpoint checksum mismatch (stored {str(payload['sha256'])[:12]}, content "
            f"{actual[:12]}): the file is corrupt; retrain or restore it (dvc checkout)"
        )
    return payload


def load_checkpoint(
    path: str | Path,
    kind: str,
    expected_cfg: Mapping[str, Any] | None = None,
    build: Builder | None = None,
) -> nn.Module:
    """Rebuild and return the model (CPU, eval mode) stored at ``path``.

    ``expected_cfg``: when given, every key in it must equal the stored model config (nested dicts are
    compared key by key; keys only in the checkpoint are ignored), else ArtifactError names the key.
    ``build``: model constructor from the config dict; default: the built-in one for ``kind``.
    The extras (epoch, val_loss, ...) are read with :func:`read_checkpoint`.
    """
    path = Path(path)
    payload = read_checkpoint(path)
    if payload["kind"] != kind:
        raise ArtifactError(f"{path}: checkpoint holds a {payload['kind']!r} model, expected {kind!r}")
    stored = payload["model_cfg"]
    if expected_cfg is not None:
        want = to_dict(expected_cfg)
        key = first_difference(stored, want)
        if key is not None:
            raise ArtifactError(
                f"{path}: checkpoint was trained with {key}={_lookup(stored, key)!r}, params say "
                f"{_lookup(want, key)!r}; retrain or restore the matching params"
            )
    builder = build or BUILDERS.get(kind)
    if builder is None:
        raise ArtifactError(f"{path}: no model builder for kind {kind!r}; pass build=")
    try:
        model = builder(stored)
        model.load_state_dict(payload["state_dict"], strict=True)
    except (ConfigError, RuntimeError, ValueError, TypeError, KeyError) as exc:
        raise ArtifactError(f"{path}: checkpoint does not fit the {kind} model ({_reason(exc)})") from None
    return model.eval()
