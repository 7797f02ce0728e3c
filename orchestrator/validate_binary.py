"""The platform-binary check: whether an FMU file holds the co-simulation binary
that the run loads on this platform (`ModelView.platform_binary`)."""
from __future__ import annotations

import zipfile
from pathlib import Path

from .model_view import ModelView
from .problems import display_path


def missing_binary(path: Path, view: ModelView) -> str | None:
    """Why the run cannot load the FMU's co-simulation binary on this platform, or None."""
    want = view.platform_binary
    try:
        if path.is_dir():
            names = {p.relative_to(path).as_posix() for p in path.rglob("*") if p.is_file()}
        else:
            with zipfile.ZipFile(path) as zf:
                names = set(zf.namelist())
    except (OSError, zipfile.BadZipFile) as exc:
        return f"cannot list the files of {display_path(path)}: {exc}"
    if want in names:
        return None
    others = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
    return (f"{display_path(path)} has no binary for this platform ({want} missing"
            + (f"; it has binaries for {', '.join(others)})" if others else "; it has no binaries)"))
