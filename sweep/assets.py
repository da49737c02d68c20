"""The files a run reads (plant FMU, mapping, ECU coefficients, road CSV), shipped to workers.

A worker needs only the project installed: the client reads every file once, by content
(SHA-256), and the worker writes each into its own scratch folder the first time a run needs
it, so there is no build on the worker and no shared disk. The default plant is the embedded
FMU, resolved (and built, on the client) like ``hil-run`` resolves it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

from hil.config import RunConfig
from hil.errors import ConfigError
from hil.plant.factory import default_fmu, is_system_file

#: The RunConfig fields that name a file (``road_file`` is ``road_options["csv_path"]``).
FILE_FIELDS = ("fmu", "mapping", "coefficients", "road_file")


@dataclass(frozen=True)
class Asset:
    """One file's name and bytes, known by its SHA-256 ``digest``."""

    name: str
    digest: str
    data: bytes


def files_of(config: RunConfig) -> dict[str, Path]:
    """The files ``config`` reads, by field; the plant's FMU always (the default resolved)."""
    out = {"fmu": Path(config.fmu) if config.fmu else default_fmu(config.fmi_version)}
    if config.mapping is not None:
        out["mapping"] = Path(config.mapping)
    if config.coefficients is not None:
        out["coefficients"] = Path(config.coefficients)
    if config.road_options.get("csv_path") is not None:
        out["road_file"] = Path(config.road_options["csv_path"])
    return out


def with_files(config: RunConfig, paths: dict[str, Path]) -> RunConfig:
    """``config`` reading the files at ``paths`` (by field) instead."""
    changes = {f: paths[f] for f in ("fmu", "mapping", "coefficients") if f in paths}
    if "road_file" in paths:
        changes["road_options"] = {**config.road_options, "csv_path": paths["road_file"]}
    return replace(config, **changes)


class AssetReader:
    """Reads each file once on the client; the assets read so far by digest."""

    def __init__(self) -> None:
        self.assets: dict[str, Asset] = {}
        self._by_path: dict[Path, str] = {}

    def digest(self, field: str, path: Path) -> str:
        """The digest of the file at ``path`` (read now, or earlier); ConfigError naming the
        key when it cannot be shipped."""
        path = path.resolve()
        if path in self._by_path:
            return self._by_path[path]
        if field == "fmu" and is_system_file(path):
            raise ConfigError(f"fmu: '{path}' is a system of FMUs; a sweep ships single "
                                 "FMU files to its workers")
        try:
            data = path.read_bytes()
        except OSError as exc:
            key = {"mapping": "map"}.get(field, field)
            raise ConfigError(f"{key}: cannot read '{path}' ({exc.strerror})") from exc
        digest = hashlib.sha256(data).hexdigest()
        self.assets.setdefault(digest, Asset(path.name, digest, data))
        self._by_path[path] = digest
        return digest


def write_assets(assets: dict[str, Asset], needed: dict[str, str], folder: Path,
                 written: dict[str, Path]) -> dict[str, Path]:
    """The local path of each needed file (field -> digest), writing under ``folder`` the
    ones not yet in ``written`` (digest -> path, updated)."""
    out = {}
    for field, digest in needed.items():
        if digest not in written:
            asset = assets[digest]
            target = folder / digest[:16] / asset.name
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(target.name + ".part")
            tmp.write_bytes(asset.data)
            tmp.replace(target)
            written[digest] = target
        out[field] = written[digest]
    return out
