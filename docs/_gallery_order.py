"""The gallery's order: from the first call to the larger jobs (sphinx-gallery sort key)."""

ORDER = [
    "plot_texcoords.py",
    "plot_precision.py",
    "plot_render_modes.py",
    "plot_fakes.py",
    "plot_refinement.py",
    "plot_trimesh.py",
    "plot_envmap_conversions.py",
    "plot_turntable.py",
    "plot_dask_batch.py",
]


class ReadingOrder:
    """Examples in ORDER first, in that order; any other after them, by name."""

    def __init__(self, src_dir: str) -> None:
        self.src_dir = src_dir

    def __call__(self, filename: str) -> tuple[int, str]:
        return (ORDER.index(filename) if filename in ORDER else len(ORDER), filename)

    def __repr__(self) -> str:  # sphinx-gallery keys its cache on this
        return "ReadingOrder"
