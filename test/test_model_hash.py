"""model_sha256: a model whose hash differs is refused before anything loads it (Ultralytics
unpickles a .pt and evaluates an export's metadata.yaml: a model is code)."""

import hashlib
import os
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest
import yaml

from lib_helpers import ROOT, cli_env
from rescue_vslam.detection import model_hash
from rescue_vslam.detection.detector import Detector, default_model_path
from rescue_vslam.errors import InputError
from rescue_vslam.params.loader import load_config

WRONG = "0" * 64


@pytest.fixture(scope="module")
def model_copy(tmp_path_factory):
    """A private copy of the default model (a file or an export folder)."""
    source = os.path.realpath(default_model_path())
    target = str(tmp_path_factory.mktemp("model") / os.path.basename(source))
    if os.path.isdir(source):
        shutil.copytree(source, target)
    else:
        shutil.copyfile(source, target)
    return target


def shell_hash(path):
    """What the README tells users to run."""
    if os.path.isdir(path):
        command = "cd \"$1\" && find . -type f | LC_ALL=C sort | xargs sha256sum | sha256sum"
    else:
        command = "sha256sum \"$1\""
    out = subprocess.run(["bash", "-c", command, "_", path], capture_output=True, text=True,
                         check=True).stdout
    return out.split()[0]


def test_hash_of_a_file_and_of_a_folder(tmp_path):
    f = tmp_path / "m.pt"
    f.write_bytes(b"not really a model\n" * 1000)
    assert model_hash.model_sha256(str(f)) == hashlib.sha256(f.read_bytes()).hexdigest()
    assert model_hash.model_sha256(str(f)) == shell_hash(str(f))
    folder = tmp_path / "export"
    (folder / "sub").mkdir(parents=True)
    (folder / "metadata.yaml").write_text("names: {0: person}\n")
    (folder / "b.bin").write_bytes(bytes(range(256)))
    (folder / "sub" / "Z.xml").write_text("<net/>")
    (folder / "_a").write_text("x")
    first = model_hash.model_sha256(str(folder))
    assert first == shell_hash(str(folder))
    (folder / "metadata.yaml").write_text("names: {0: persona}\n")   # a one-letter change
    assert model_hash.model_sha256(str(folder)) != first


def test_copy_of_the_model_has_the_shell_hash(model_copy):
    assert model_hash.model_sha256(model_copy) == shell_hash(model_copy)


def test_wrong_hash_is_refused_before_ultralytics_is_asked(model_copy, monkeypatch):
    import ultralytics
    called = []
    monkeypatch.setattr(ultralytics, "YOLO", lambda *a, **k: called.append(a))
    with pytest.raises(InputError) as err:
        Detector(model_copy, model_sha256=WRONG)
    assert err.value.key == "model_sha256"
    message = str(err.value)
    assert "'model_sha256'" in message and model_copy in message and WRONG in message
    assert "\n" not in message
    assert called == []          # Ultralytics never saw the file


def test_right_hash_loads_and_detects(model_copy):
    digest = model_hash.model_sha256(model_copy)
    detector = Detector(model_copy, model_sha256=digest.upper())   # hex digits, any case
    assert detector.detect(np.zeros((64, 64, 3), np.uint8)) == []


def test_tampered_folder_is_refused(model_copy, tmp_path):
    if not os.path.isdir(model_copy):
        pytest.skip("the default model is a single file")
    digest = model_hash.model_sha256(model_copy)
    tampered = str(tmp_path / "tampered")
    shutil.copytree(model_copy, tampered)
    with open(os.path.join(tampered, "metadata.yaml"), "a") as f:
        f.write("# an extra line\n")
    with pytest.raises(InputError, match="model_sha256"):
        Detector(tampered, model_sha256=digest)


@pytest.mark.parametrize("value", ["abc", "g" * 64, "0" * 63, 12, ["0" * 64]])
def test_bad_model_sha256_values_name_the_key(tmp_path, value):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"model_sha256": value}))
    with pytest.raises(InputError, match="'model_sha256'.*64 hex digits") as err:
        load_config(str(path))
    assert err.value.key == "model_sha256"


def test_cli_wrong_hash_is_one_line_exit_2(tmp_path, model_copy):
    image = tmp_path / "frame.png"
    cv2.imwrite(str(image), np.full((48, 64, 3), 90, np.uint8))
    config = tmp_path / "pinned.yaml"
    config.write_text(yaml.safe_dump({"model_sha256": WRONG}))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "rescue_vslam", "image", str(image), "--model",
                           model_copy, "--config", str(config), "--out", str(out)],
                          cwd=ROOT, env=cli_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    errors = [l for l in proc.stderr.splitlines() if l.startswith("error:")]
    assert len(errors) == 1 and "model_sha256" in errors[0] and "Traceback" not in proc.stderr
    assert not (out / "recommendations.csv").exists()


def test_model_hash_command(model_copy, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "rescue_vslam.detection.model_hash", model_copy],
                          cwd=ROOT, env=cli_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == model_hash.model_sha256(model_copy)
    proc = subprocess.run([sys.executable, "-m", "rescue_vslam.detection.model_hash",
                           str(tmp_path / "none")], cwd=ROOT, env=cli_env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.startswith("error: model not found")
