"""Progress bars for long work: tqdm when it is installed and wanted, else a silent stand-in."""

from __future__ import annotations

__all__ = ["progress_bar"]


class _NoBar:
    """Stands in for a tqdm bar when no progress is shown (tqdm is needed only for the bar)."""

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        pass

    def set_description(self, text: str, refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def progress_bar(total: int, desc: str, enabled: bool = True, **kwargs):
    """A tqdm bar over ``total`` items (``kwargs`` go to tqdm), or a no-op bar if disabled or missing."""
    if not enabled:
        return _NoBar()
    try:
        from tqdm.auto import tqdm
    except ImportError:  # the bar is a convenience
        return _NoBar()
    return tqdm(total=total, desc=desc, dynamic_ncols=True, **kwargs)
