"""Safe persistence of the flyability models: skops files, pinned types, metadata checks.

Persistence is skops (``skops.io``), never pickle. Before loading, every type named in the
file's schema must be in :data:`ALLOWED_TYPES` (a pinned, explicit list), and
``skops.io.get_untrusted_types`` must return only names in :data:`TRUSTED_TYPES`, which is
then passed to ``skops.io.load(trusted=...)``. The JSON sidecar records the SHA-256 of the
model file (checked: a tampered file is refused), of the training CSV, and the scikit-learn
and skops versions. Compatibility rule (:func:`sklearn_compatible`): a model loads on the
scikit-learn *minor release* it was saved with (same major.minor, any patch level);
another minor release is an error, or only a warning with ``allow_version_mismatch=True``.
``pyproject.toml`` declares the matching range (``scikit-learn>=1.9,<1.10`` for the committed
models), so a fresh install gets a scikit-learn that loads them.

A folder's classifier files (both strategies' ``.skops`` and sidecars, ``metrics.json``) are
replaced together by :func:`drake_ca.core.atomic.atomic_group`; loading first finishes an
interrupted replacement (:func:`drake_ca.core.atomic.recover_group`). :mod:`drake_ca.flyability.classifier`
re-exports the public names.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import recover_group
from drake_ca.core.paths import MODELS_DIR
from drake_ca.flyability.features import FEATURE_NAMES

DEFAULT_MODELS_DIR = MODELS_DIR
"""Where the committed models, their metadata and metrics.json live."""

ALLOWED_TYPES = (
    "builtins.dict",
    "builtins.list",
    "builtins.str",
    "builtins.tuple",
    "numpy.float64",
    "numpy.int64",
    "numpy.ndarray",
    "numpy.random._generator.Generator",
    "numpy.uint64",
    "sklearn._loss._loss.CyHalfBinomialLoss",
    "sklearn._loss.link.Interval",
    "sklearn._loss.link.LogitLink",
    "sklearn._loss.loss.HalfBinomialLoss",
    "sklearn.ensemble._bagging.BaggingClassifier",
    "sklearn.ensemble._hist_gradient_boosting.binning._BinMapper",
    "sklearn.ensemble._hist_gradient_boosting.gradient_boosting.HistGradientBoostingClassifier",
    "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
    "sklearn.linear_model._logistic.LogisticRegression",
    "sklearn.metrics._dist_metrics.EuclideanDistance64",
    "sklearn.neighbors._classification.KNeighborsClassifier",
    "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.pipeline.Pipeline",
    "sklearn.preprocessing._data.StandardScaler",
    "sklearn.preprocessing._label.LabelEncoder",
    "sklearn.svm._classes.SVC",
    "sklearn.tree._classes.DecisionTreeClassifier",
    "sklearn.tree._tree.Tree",
)
"""Every type a model file may mention (checked against the file's schema before loading).

The union over all candidate model families of :func:`drake_ca.flyability.fit._candidates`
with scikit-learn 1.9 / skops 0.16 (pinned; ``tests/flyability/test_classifier.py`` checks the
committed files against it)."""
TRUSTED_TYPES = (
    "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
    "sklearn.metrics._dist_metrics.EuclideanDistance64",
    "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.tree._tree.Tree",
)
"""Types skops does not trust by default that we pass to ``skops.io.load(trusted=...)``."""


class ModelFileError(ValueError):
    """A model file or its metadata failed a safety or consistency check."""


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()




MODEL_STRATEGIES = ("dc", "sc")


def models_sha256(models_dir: str | os.PathLike) -> str:
    """One SHA-256 over a models folder's classifier files: each strategy's sidecar
    ``flyability_<s>.json`` and the model file it names (ModelFileError if one is missing)."""
    models_dir = Path(models_dir)
    h = hashlib.sha256()
    for strategy in MODEL_STRATEGIES:
        meta_path = models_dir / f"flyability_{strategy}.json"
        meta = read_sidecar(meta_path)
        model_path = models_dir / meta["model_file"]
        if not model_path.is_file():
            raise ModelFileError(f"{model_path}: model file missing; run `drake-ca classifier fit`")
        for path in (meta_path, model_path):
            h.update(f"{path.name}:{sha256_file(path)}\n".encode())
    return h.hexdigest()


SIDECAR_FIELDS = {"model_file": str, "model_sha256": str, "features": str, "model": str,
                  "versions": dict}
"""Fields of a model's JSON sidecar that loading reads, and their JSON types."""


def read_sidecar(meta_path: str | os.PathLike) -> dict:
    """A model's JSON sidecar, checked field by field (ModelFileError, one line)."""
    meta_path = Path(meta_path)
    try:
        recover_group(meta_path.parent)  # finish an interrupted `classifier fit`
    except OSError as exc:
        raise ModelFileError(f"{meta_path.parent}: an interrupted model replacement cannot be "
                             f"finished ({exc.strerror})") from None
    if not meta_path.is_file():
        what = "is a folder, not a file" if meta_path.is_dir() else "metadata missing"
        raise ModelFileError(f"{meta_path}: {what}; run `drake-ca classifier fit`")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, RecursionError, ValueError) as exc:
        raise ModelFileError(f"{meta_path}: not readable JSON ({type(exc).__name__})") from None
    if not isinstance(meta, dict):
        raise ModelFileError(f"{meta_path}: the sidecar must hold a JSON object")
    for key, kind in SIDECAR_FIELDS.items():
        if key not in meta:
            raise ModelFileError(f"{meta_path}: field {key!r} is missing")
        if not isinstance(meta[key], kind):
            raise ModelFileError(f"{meta_path}: field {key!r} must be a JSON {kind.__name__}, "
                                 f"not {type(meta[key]).__name__}")
    kinds = sorted({kind for kind, _ in FEATURE_NAMES})
    if meta["features"] not in kinds:
        raise ModelFileError(f"{meta_path}: features={meta['features']!r} is not one of {kinds}")
    if Path(meta["model_file"]).name != meta["model_file"]:
        raise ModelFileError(f"{meta_path}: model_file={meta['model_file']!r} must be a file "
                             "name in the same folder")
    return meta


def _versions() -> dict:
    import scipy
    import sklearn
    import skops

    return {"scikit-learn": sklearn.__version__, "skops": skops.__version__,
            "numpy": np.__version__, "scipy": scipy.__version__}


def _schema_types(path: Path) -> set[str]:
    """All ``module.Class`` names mentioned in a skops file's schema."""
    try:
        with zipfile.ZipFile(path) as zf:
            schema = json.loads(zf.read("schema.json"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: not a readable skops file ({exc})") from exc
    found: set[str] = set()

    def walk(node):
        if isinstance(node, dict):
            if "__module__" in node and "__class__" in node:
                found.add(f"{node['__module__']}.{node['__class__']}")
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(schema)
    return found


def _major_minor(version: str) -> tuple[int, int] | None:
    parts = str(version).split(".")
    try:
        return int(parts[0]), int("".join(c for c in parts[1] if c.isdigit()) or "x")
    except (IndexError, ValueError):
        return None


def sklearn_compatible(trained: str, running: str) -> bool:
    """True when a model saved with scikit-learn ``trained`` may be loaded by ``running``:
    the same major.minor release (patch releases keep estimator internals)."""
    a, b = _major_minor(trained), _major_minor(running)
    return a is not None and a == b


def load_model_file(model_path: str | os.PathLike, meta: dict | None = None, *,
                    allow_version_mismatch: bool = False):
    """Load one skops model after the hash, type and version checks (ModelFileError)."""
    import sklearn
    import skops.io as sio

    model_path = Path(model_path)
    if not model_path.is_file():
        raise ModelFileError(f"{model_path}: model file missing; run `drake-ca classifier fit`")
    if meta is not None:
        digest = sha256_file(model_path)
        if digest != meta.get("model_sha256"):
            raise ModelFileError(
                f"{model_path}: SHA-256 {digest} does not match the metadata's "
                f"{meta.get('model_sha256')}; the file was modified or replaced (refit it)")
        versions = meta.get("versions")
        trained = versions.get("scikit-learn") if isinstance(versions, dict) else None
        if not sklearn_compatible(trained, sklearn.__version__):
            msg = (f"{model_path}: trained with scikit-learn {trained}, running "
                   f"{sklearn.__version__} (loading needs the same major.minor release); "
                   "install that release or refit with `drake-ca classifier fit`")
            if not allow_version_mismatch:
                raise ModelFileError(msg)
            warnings.warn(msg, stacklevel=2)
    unknown = sorted(_schema_types(model_path) - set(ALLOWED_TYPES))
    if unknown:
        raise ModelFileError(f"{model_path}: contains types outside the allowed list: {unknown}")
    untrusted = sorted(set(sio.get_untrusted_types(file=model_path)) - set(TRUSTED_TYPES))
    if untrusted:
        raise ModelFileError(f"{model_path}: contains untrusted types: {untrusted}")
    return sio.load(model_path, trusted=list(TRUSTED_TYPES))
