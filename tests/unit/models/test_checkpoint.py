"""Checkpoint round trip and one-line ArtifactErrors."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from test_fm_im_models import SMALL_FM, SMALL_IM, random_batch  # same directory (pytest rootdir import)
from torch import nn

from neuroplan.codec import reduce_state
from neuroplan.config import FMConfig, to_dict
from neuroplan.errors import ArtifactError
from neuroplan.models import ForwardModel, InverseModel, load_checkpoint, read_checkpoint, save_checkpoint
from neuroplan.models.checkpoint import SCHEMA_VERSION


@pytest.fixture()
def fm_file(tmp_path: Path) -> tuple[Path, ForwardModel]:
    torch.manual_seed(3)
    fm = ForwardModel(SMALL_FM)
    fm.fit_normalization(*random_batch(30))
    with torch.no_grad():
        fm.head_w.normal_(0, 0.3)
    path = save_checkpoint(
        tmp_path / "fm" / "model.pt", fm, "fm", to_dict(SMALL_FM), {"epoch": 4, "val_loss": 0.5}
    )
    return path, fm


def test_round_trip_identical_outputs(fm_file: tuple[Path, ForwardModel]) -> None:
    path, fm = fm_file
    loaded = load_checkpoint(path, "fm", expected_cfg=to_dict(SMALL_FM))
    s, a, _ = random_batch(20, seed=9)
    st, at = torch.as_tensor(s).float(), torch.as_tensor(a).float()
    with torch.no_grad():
        assert torch.equal(fm.eval()(st, at), loaded(st, at))
    raw = read_checkpoint(path)
    assert raw["extra"] == {"epoch": 4, "val_loss": 0.5}
    assert raw["kind"] == "fm" and raw["schema_version"] == SCHEMA_VERSION
    assert not list(path.parent.glob("*.tmp"))


def test_the_same_weights_give_the_same_bytes(fm_file: tuple[Path, ForwardModel], tmp_path: Path) -> None:
    """Identical work, identical outputs: DVC reruns every stage downstream of a changed file."""
    path, fm = fm_file
    again = save_checkpoint(
        tmp_path / "other" / "model.pt", fm, "fm", to_dict(SMALL_FM), {"epoch": 4, "val_loss": 0.5}
    )
    assert again.read_bytes() == path.read_bytes()


def test_im_round_trip(tmp_path: Path) -> None:
    im = InverseModel(SMALL_IM)
    s, a, s_next = random_batch(30)
    im.fit_normalization(s, reduce_state(s_next), a)
    path = save_checkpoint(tmp_path / "im.pt", im, "im", to_dict(SMALL_IM), {})
    loaded = load_checkpoint(path, "im")
    st, sr = torch.as_tensor(s).float(), torch.as_tensor(reduce_state(s_next)).float()
    with torch.no_grad():
        assert torch.equal(im(st, sr), loaded(st, sr))


def _one_line(exc: pytest.ExceptionInfo, *words: str) -> None:
    msg = str(exc.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_config_mismatch_names_key(fm_file: tuple[Path, ForwardModel]) -> None:
    path, _ = fm_file
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(path, "fm", expected_cfg=to_dict(FMConfig(trunk=[64], head_hidden=16)))
    _one_line(exc, str(path), "trunk")
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(path, "fm", expected_cfg={"train": {"lr": 0.5}})
    _one_line(exc, "train.lr")


def test_wrong_kind_missing_and_corrupt(fm_file: tuple[Path, ForwardModel], tmp_path: Path) -> None:
    path, _ = fm_file
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(path, "im")
    _one_line(exc, str(path), "'fm'")
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(tmp_path / "nope.pt", "fm")
    _one_line(exc, "nope.pt", "not found")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(bad, "fm")
    _one_line(exc, "bad.pt", "corrupt")
    other = tmp_path / "other.pt"
    torch.save({"hello": torch.zeros(1)}, other)
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(other, "fm")
    _one_line(exc, "other.pt")


def test_generic_builder_for_other_kinds(tmp_path: Path) -> None:
    model = nn.Linear(3, 2)
    path = save_checkpoint(tmp_path / "tm.pt", model, "tm", {"d_in": 3, "d_out": 2}, {"epoch": 1})
    loaded = load_checkpoint(path, "tm", build=lambda c: nn.Linear(c["d_in"], c["d_out"]))
    assert torch.equal(loaded.weight, model.weight)
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(path, "tm", build=lambda _c: nn.Linear(4, 2))
    _one_line(exc, "tm.pt", "does not fit")
    with pytest.raises(ArtifactError):
        load_checkpoint(path, "tm")


def _largest_tensor_offset(path: Path, model: nn.Module) -> int:
    """Where the bytes of the model's largest tensor start in the file (they are stored raw)."""
    biggest = max(model.state_dict().values(), key=lambda t: t.numel())
    offset = path.read_bytes().find(biggest.detach().contiguous().numpy().tobytes())
    assert offset > 0
    return offset


def test_flipped_bytes_inside_the_weights_are_one_line(fm_file: tuple[Path, ForwardModel]) -> None:
    """torch.load has no checksum of its own: 64 flipped bytes in a tensor would load and plan."""
    path, fm = fm_file
    data = bytearray(path.read_bytes())
    start = _largest_tensor_offset(path, fm) + 8
    data[start : start + 64] = bytes(b ^ 0xFF for b in data[start : start + 64])
    path.write_bytes(bytes(data))
    for read in (lambda: load_checkpoint(path, "fm"), lambda: read_checkpoint(path)):
        with pytest.raises(ArtifactError) as exc:
            read()
        _one_line(exc, str(path), "checksum mismatch", "corrupt")


def test_a_checkpoint_without_a_checksum_is_refused(
    fm_file: tuple[Path, ForwardModel], tmp_path: Path
) -> None:
    path, _ = fm_file
    payload = torch.load(path, weights_only=True)
    del payload["sha256"]
    old = tmp_path / "old.pt"
    torch.save(payload, old)
    with pytest.raises(ArtifactError) as exc:
        load_checkpoint(old, "fm")
    _one_line(exc, "old.pt", "'sha256'", "retrain")
