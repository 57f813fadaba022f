"""spheremap on dask: lazy texture coordinates and batches of frames on a cluster.

Needs the optional extra: ``pip install 'spheremap[dask]'`` (dask.array and
dask.distributed); the rest of spheremap never imports dask.

Design notes
------------
**Texture coordinates are a blockwise map.** :func:`sphere_texcoords`,
:func:`normal_texcoords`, :func:`matcap_texcoords` and
:func:`sphere_directions` broadcast their inputs' leading axes as the numpy
functions do, keep the trailing axis (of 3, or 2) in one chunk, rechunking
it when it is split, and map the numpy function over the blocks: one task
per block, nothing computed until asked. A vertex's result does not depend
on where it lies in an array (the kernels pad the last partial vector and
run it through the same code), so the result equals the numpy call on the
same data bit for bit, however the array is chunked. Arguments are checked
when the graph is built, with the numpy API's messages; a modelview is
checked by the numpy function itself on one vertex.

**Threads.** Each block calls the Rust kernel with the GIL released, so
the blocks of a threaded scheduler run at once. The kernels' thread pool is
one per process, of ``spheremap.get_num_threads()`` threads, shared by
every caller: a dask thread that hands a large block (65536 vertices or
more) to the pool waits while the pool works, and a smaller block runs on
the dask thread itself (a float32 ``sphere_texcoords`` block of 16384
vertices or more is shared with the pool only when no other such call is
running, so concurrent blocks each keep to their own thread). So however many dask threads there are, at most
``max(dask threads, pool threads)`` threads compute at a time; they never
multiply. A dask worker that should use one core per task can set
``SPHEREMAP_NUM_THREADS=1`` in its environment (the cluster
:func:`render_frames` starts does).

**Frames are one task each.** :func:`render_frames` scatters the scene
(mesh arrays and environment data) to the workers once per batch and
submits one task per frame that renders it and writes the file through a
temporary name, ``fsync`` and a rename (``spheremap._frames``): a file is
complete or absent, whichever worker died when. A worker killed mid-batch
loses only its running frame, which the scheduler runs again elsewhere;
its temporary file is removed at the end of the batch. A rerun checks each
existing frame (it must decode to its last row at the requested size) and
renders only the others.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import threading
import uuid
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable, List, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

try:
    import dask.array as da
    from dask.array.core import unify_chunks
except ImportError as _exc:  # pragma: no cover - exercised only without the extra
    raise ModuleNotFoundError(
        "spheremap.dask needs dask: pip install 'spheremap[dask]', or pip install 'dask[array,distributed]'"
    ) from _exc

from . import _arrays, _frames, fakes, texgen
from .envmap import Environment
from .prepared import Texture
from .scene import Camera, Scene, Transform

__all__ = [
    "sphere_texcoords",
    "normal_texcoords",
    "matcap_texcoords",
    "sphere_directions",
    "render_frames",
]


# ---------------------------------------------------------------------------
# Texture coordinates on dask arrays


def _as_dask(name: str, a: Any, size: int) -> "da.Array":
    """A dask array of a real dtype with trailing axis ``size`` in one chunk."""
    if isinstance(a, da.Array):
        arr = a
        if arr.dtype.kind not in "biuf":
            raise TypeError(f"{name} must have a real numeric dtype, got {arr.dtype}")
    else:
        arr = da.asarray(_arrays.as_real_array(name, a))
    if any(isinstance(s, float) and math.isnan(s) for s in arr.shape):
        raise ValueError(f"{name} has unknown chunk sizes, shape {arr.shape}: call {name}.compute_chunk_sizes() first")
    if arr.ndim < 1 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got shape {arr.shape}")
    if len(arr.chunks[-1]) > 1:
        arr = arr.rechunk({arr.ndim - 1: size})
    return arr


def _aligned(names: Tuple[str, ...], arrays: Tuple["da.Array", ...], size: int) -> List["da.Array"]:
    """The arrays broadcast to one leading shape and chunked alike."""
    lead = _arrays.broadcast_lead(names, arrays)  # type: ignore[arg-type]
    shaped = [a if a.shape[:-1] == lead else da.broadcast_to(a, lead + (size,)) for a in arrays]
    index = tuple(range(len(lead) + 1))
    pairs: List[Any] = []
    for a in shaped:
        pairs += [a, index]
    _, unified = unify_chunks(*pairs)
    return list(unified)


def _map(function: Callable[..., np.ndarray], token: str, inputs: List["da.Array"], dtype: np.dtype, size: int, **kwargs: Any) -> "da.Array":
    first = inputs[0]
    return da.map_blocks(
        function,
        *inputs,
        dtype=dtype,
        chunks=first.chunks[:-1] + ((size,),),
        meta=np.empty((0,) * first.ndim, dtype=dtype),
        token=token,
        **kwargs,
    )


def _aligned_block(a: np.ndarray) -> np.ndarray:
    """``a``, copied if its data is not aligned to its dtype.

    A block that arrived from another worker can lie at any byte offset of
    the message it came in, and the kernels read whole elements.
    """
    return a if a.flags.aligned else a.copy()


def _texcoord_block(p: np.ndarray, n: np.ndarray, *, modelview: Optional[np.ndarray], precision: str) -> np.ndarray:
    return texgen.sphere_texcoords(_aligned_block(p), _aligned_block(n), modelview, precision=precision)


def sphere_texcoords(
    positions: Any,
    normals: Any,
    modelview: Optional[ArrayLike] = None,
    *,
    precision: str = "exact",
) -> "da.Array":
    """GL_SPHERE_MAP texture coordinates of dask arrays of vertices, lazily.

    The same function as :func:`spheremap.sphere_texcoords`, block by
    block: see it for the formula, the special cases and the accuracy
    bounds (``"exact"`` 4e-7, ``"fast"`` 1e-6, ``"approx"`` 3.8e-4 for
    float32 input), which hold here unchanged since every block is computed
    by it; the result equals the numpy call on the same data bit for bit.

    Parameters
    ----------
    positions, normals : dask.array.Array or array_like, shape (..., 3)
        Leading shapes broadcast, and chunks are unified; the trailing axis
        is rechunked into one chunk if it is split. A numpy array becomes a
        dask array of one chunk.
    modelview : array_like, shape (4, 4), optional
        As for :func:`spheremap.sphere_texcoords`; checked now.
    precision : {"exact", "fast", "approx"}

    Returns
    -------
    dask.array.Array, shape (..., 2)
        Chunked as the unified inputs along the leading axes; float32 for
        float32, float16, bool and small integer inputs, float64 otherwise.

    Notes
    -----
    Blocks run the Rust kernels with the GIL released, so threaded
    schedulers run them in parallel without multiplying threads (module
    notes).

    Examples
    --------
    >>> import dask.array as da
    >>> import spheremap.dask
    >>> p = da.from_array([[0.0, 0.0, -5.0], [0.0, 0.0, -5.0]], chunks=(1, 3)).astype("float32")
    >>> n = da.from_array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], chunks=(1, 3)).astype("float32")
    >>> st = spheremap.dask.sphere_texcoords(p, n)
    >>> st.chunks
    ((1, 1), (2,))
    >>> st.compute()
    array([[0.5, 0.5],
           [1. , 0.5]], dtype=float32)
    """
    precision = _arrays.check_precision(precision)
    p = _as_dask("positions", positions, 3)
    n = _as_dask("normals", normals, 3)
    dtype = _arrays.float_type(p, n)  # type: ignore[arg-type]
    mv = None if modelview is None else _arrays.matrix("modelview", modelview)
    if mv is not None:  # the numpy function's own checks (affine, invertible), now rather than at compute
        texgen.sphere_texcoords(np.zeros((1, 3), dtype), np.ones((1, 3), dtype), mv, precision=precision)
    p, n = _aligned(("positions", "normals"), (p, n), 3)
    return _map(_texcoord_block, "sphere_texcoords", [p, n], dtype, 2, modelview=mv, precision=precision)


def _fake_block(p: np.ndarray, n: np.ndarray, *, which: str, modelview: Optional[np.ndarray], scale: float) -> np.ndarray:
    p, n = _aligned_block(p), _aligned_block(n)
    if which == "normal":
        return fakes.normal_texcoords(p, n, modelview)
    return fakes.matcap_texcoords(p, n, modelview, scale=scale)


def _fake(which: str, positions: Any, normals: Any, modelview: Optional[ArrayLike], scale: float) -> "da.Array":
    p = _as_dask("positions", positions, 3)
    n = _as_dask("normals", normals, 3)
    dtype = _arrays.float_type(p, n)  # type: ignore[arg-type]
    mv = None if modelview is None else _arrays.matrix("modelview", modelview)
    if mv is not None:
        fakes.normal_texcoords(np.zeros((1, 3)), np.ones((1, 3)), mv)
    p, n = _aligned(("positions", "normals"), (p, n), 3)
    return _map(_fake_block, f"{which}_texcoords", [p, n], dtype, 2, which=which, modelview=mv, scale=scale)


def normal_texcoords(positions: Any, normals: Any, modelview: Optional[ArrayLike] = None) -> "da.Array":
    """Normal-only sphere-map coordinates of dask arrays, lazily: :func:`spheremap.normal_texcoords` per block.

    Arguments, broadcasting and chunks as :func:`sphere_texcoords`; the
    result equals the numpy function's bit for bit.

    Examples
    --------
    >>> import spheremap.dask
    >>> spheremap.dask.normal_texcoords([[0, 0, -5], [3, 0, -5]], [[0, 0, 1], [1, 0, 0]]).compute()
    array([[0.5, 0.5],
           [1. , 0.5]])
    """
    return _fake("normal", positions, normals, modelview, 0.5)


def matcap_texcoords(
    positions: Any, normals: Any, modelview: Optional[ArrayLike] = None, *, scale: float = 0.5
) -> "da.Array":
    """View-corrected matcap coordinates of dask arrays, lazily: :func:`spheremap.matcap_texcoords` per block.

    Arguments, broadcasting and chunks as :func:`sphere_texcoords`; the
    result equals the numpy function's bit for bit.
    """
    return _fake("matcap", positions, normals, modelview, _arrays.positive("scale", scale))


def _directions_block(st: np.ndarray) -> np.ndarray:
    return texgen.sphere_directions(_aligned_block(st))


def sphere_directions(st: Any) -> "da.Array":
    """Unit reflection directions of dask arrays of sphere-map coordinates, lazily.

    :func:`spheremap.sphere_directions` per block (within 1 ulp per
    component; NaN outside the disk), bit-identical to it.

    Parameters
    ----------
    st : dask.array.Array or array_like, shape (..., 2)

    Returns
    -------
    dask.array.Array, shape (..., 3)

    Examples
    --------
    >>> import spheremap.dask
    >>> spheremap.dask.sphere_directions([[0.5, 0.5], [1.0, 0.5]]).compute()
    array([[ 0.,  0.,  1.],
           [ 0.,  0., -1.]])
    """
    a = _as_dask("st", st, 2)
    return _map(_directions_block, "sphere_directions", [a], _arrays.float_type(a), 3)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------
# Batches of frames


# Per worker process: the sphere maps last made from a world-fixed
# Environment, by (environment, size, view rotation). A turntable that turns
# the model sees the environment from one camera, so its frames share one
# map; each entry holds its environment, so the id in its key stays its own.
_SPHERE_MAPS: "OrderedDict[tuple, Tuple[Environment, Texture]]" = OrderedDict()
_SPHERE_MAPS_KEEP = 4
_SPHERE_MAPS_LOCK = threading.Lock()


def _sphere_map(frame: Scene) -> Optional[Texture]:
    """The frame's sphere map as a Texture, made once per view and kept (an Environment's only)."""
    env = frame.envmap
    if not isinstance(env, Environment):
        return None
    key = (id(env), frame.envmap_size, frame.camera.view_matrix()[:3, :3].round(12).tobytes())
    with _SPHERE_MAPS_LOCK:
        hit = _SPHERE_MAPS.get(key)
    if hit is not None:
        return hit[1]
    texture = Texture(frame.sphere_map())
    with _SPHERE_MAPS_LOCK:
        _SPHERE_MAPS[key] = (env, texture)
        while len(_SPHERE_MAPS) > _SPHERE_MAPS_KEEP:
            _SPHERE_MAPS.popitem(last=False)
    return texture


def _render_frame(scene: Scene, camera: Camera, transform: Optional[Transform], path: str, options: dict) -> str:
    """Render one frame on a worker and write it whole: the task of :func:`render_frames`."""
    # A scene of its own: the scattered one is shared by the worker's threads.
    frame = Scene(
        scene.mesh, camera, scene.transform if transform is None else transform,
        envmap=scene.envmap, material=scene.material, envmap_size=scene.envmap_size,
    )
    made = _sphere_map(frame)
    if made is not None:  # the same map Scene.render would make, made once per view
        background = options.get("background", "environment")
        if isinstance(background, str) and background == "environment":
            # The world behind the model comes from the Environment itself (sharp),
            # as Scene.render draws it, not from the sphere map made of it.
            options = dict(options, background=frame.background(_frame_size(options)))
        frame.envmap = made  # type: ignore[assignment]
    image = frame.render(**options)
    _frames.write_atomic(path, image)
    return path


def _frame_paths(folder: Path, name: object, count: int) -> List[Path]:
    if not isinstance(name, str):
        raise TypeError(f"name must be a str such as 'frame-{{index:05d}}.png', got {type(name).__name__}")
    try:
        names = [name.format(index=k) for k in range(count)]
    except (KeyError, IndexError, ValueError) as exc:
        raise ValueError(f"name must be a format string with one field {{index}}, such as 'frame-{{index:05d}}.png', got {name!r} ({exc})") from None
    if count > 1 and len(set(names)) != count:
        raise ValueError(f"name must give each frame its own file name, {name!r} does not (use {{index}})")
    for n in names[:1]:
        if os.sep in n or (os.altsep and os.altsep in n) or n in ("", ".", ".."):
            raise ValueError(f"name must be a file name without a folder, got {n!r}")
        _frames.check_name(Path(n))
    return [folder / n for n in names]


def _frame_size(options: dict) -> Tuple[int, int]:
    return _arrays.image_size(options.get("size", 512))


def _connect(client: Any, workers: Optional[int], tasks: int) -> Tuple[Any, List[Any]]:
    """(client to use, things to close after): the given client, one for an address, or a new LocalCluster."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise ModuleNotFoundError("render_frames needs dask.distributed: pip install 'spheremap[dask]'") from None
    if isinstance(client, Client):
        return client, []
    if isinstance(client, str):
        made = Client(client)
        return made, [made]
    if client is not None:
        raise TypeError(f"client must be None, a scheduler address or a distributed.Client, got {type(client).__name__}")
    count = workers if workers is not None else min(os.cpu_count() or 1, tasks)
    # One single-threaded worker process per core, each kernel pool of one
    # thread: a frame per core, no thread over-subscription. Its processes are
    # this call's business: their logs are silenced (a frame's failure comes
    # back through its future), and they are started with SIGINT ignored, so
    # that a Ctrl-C, which a terminal sends to the whole process group, reaches
    # this process alone, which cancels the frames and closes the cluster; the
    # workers would otherwise each print a KeyboardInterrupt traceback.
    with _sigint_ignored():
        cluster = LocalCluster(
            n_workers=count, threads_per_worker=1, processes=True, dashboard_address=None,
            env={"SPHEREMAP_NUM_THREADS": "1"}, silence_logs=logging.CRITICAL,
        )
    made = Client(cluster)
    return made, [made, cluster]


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while child processes start (they inherit it: a Python child started with SIGINT
    ignored keeps it ignored), then this process's handler back; on other threads, a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _quiet_distributed() -> None:
    """distributed's loggers in this process silenced below CRITICAL (they log every worker and task closed)."""
    for name in ("distributed", "distributed.scheduler", "distributed.client", "distributed.nanny",
                 "distributed.worker", "distributed.core", "distributed.batched", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def render_frames(
    scene: Scene,
    cameras: Sequence[Camera],
    directory: Union[str, "os.PathLike[str]"],
    *,
    client: Any = None,
    name: str = "frame-{index:05d}.png",
    overwrite: bool = False,
    transforms: Optional[Sequence[Transform]] = None,
    workers: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None,
    **render_options: Any,
) -> List[Path]:
    """Render one frame per camera on a dask cluster, each written whole; the paths in camera order.

    Parameters
    ----------
    scene : Scene
        Mesh, model transform, environment and material of every frame;
        its camera is replaced by each of ``cameras``.
    cameras : sequence of Camera
        One per frame.
    directory : path
        Where the frames go; made if missing. Must be readable and writable
        by the workers (a shared file system on a cluster of machines).
    client : None, str or distributed.Client
        ``None`` starts a ``LocalCluster`` of ``workers`` single-threaded
        worker processes (default: one per core, at most one per frame) and
        closes it afterwards; a scheduler address connects to that cluster;
        a ``Client`` is used as it is (and left open).
    name : str
        File name of frame ``index``, a ``str.format`` pattern; the
        extension picks the format (PNG by default).
    overwrite : bool
        Render every frame. By default a frame whose file exists, decodes to
        its last row and has the requested size is kept and not rendered
        again; any other file under its name is replaced.
    transforms : sequence of Transform, optional
        A model transform per frame (a turntable), instead of the scene's.
    workers : int, optional
        Worker processes of the cluster started when ``client`` is None.
    progress : callable(done, total), optional
        Called on the calling thread as frames finish, kept ones included.
    **render_options
        Passed to :meth:`Scene.render`: ``size``, ``mode``, ``mapping``,
        ``filter``, ``background``, ``supersample``, ...

    Returns
    -------
    list of pathlib.Path
        One per camera, in their order, each a complete file.

    Raises
    ------
    OSError
        The folder cannot be made or written, or a frame cannot be written
        (a full disk, say): raised once, naming the file and the reason,
        after the other frames are cancelled; frames finished before stay
        complete, and no temporary file is left.
    TypeError, ValueError
        Bad arguments, found before any work is sent; bad render options
        are reported as ``Scene.render`` reports them.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a spheremap.Scene, got {type(scene).__name__}")
    try:
        cams = list(cameras)
    except TypeError:
        raise TypeError(f"cameras must be a sequence of spheremap.Camera, got {type(cameras).__name__}") from None
    for k, c in enumerate(cams):
        if not isinstance(c, Camera):
            raise TypeError(f"cameras[{k}] must be a spheremap.Camera, got {type(c).__name__}")
    spins: List[Optional[Transform]] = [None] * len(cams)
    if transforms is not None:
        spins = list(transforms)
        if len(spins) != len(cams):
            raise ValueError(f"transforms must have one entry per camera ({len(cams)}), got {len(spins)}")
        for k, t in enumerate(spins):
            if not isinstance(t, Transform):
                raise TypeError(f"transforms[{k}] must be a spheremap.Transform, got {type(t).__name__}")
    if not isinstance(overwrite, (bool, np.bool_)):
        raise TypeError(f"overwrite must be a bool, got {type(overwrite).__name__}")
    if workers is not None:
        workers = _arrays.index("workers", workers)
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
    size = _frame_size(render_options)
    folder = Path(directory)
    paths = _frame_paths(folder, name, len(cams))
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot make the frame folder {folder}: {exc.strerror}") from None
    _frames.probe_folder(folder)

    todo = []
    for k, path in enumerate(paths):
        for stale in _frames.temp_files(path):  # left by a writer that was killed
            stale.unlink(missing_ok=True)
        if overwrite or not _frames.is_complete(path, size):
            todo.append(k)
    total = len(paths)
    done = total - len(todo)
    if progress is not None:
        progress(done, total)
    if not todo:
        return paths

    options = dict(render_options)
    active, to_close = _connect(client, workers, len(todo))
    try:
        from distributed import as_completed

        # The scene's arrays (mesh, environment data) go to the workers once.
        shared = active.scatter(scene, broadcast=True, hash=False)
        batch = uuid.uuid4().hex[:12]
        futures = [
            active.submit(
                _render_frame, shared, cams[k], spins[k], str(paths[k]), options,
                key=f"spheremap-frame-{batch}-{k}", pure=False,
            )
            for k in todo
        ]
        try:
            for future in as_completed(futures):
                future.result()  # raises the frame's own error
                done += 1
                if progress is not None:
                    progress(done, total)
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt):
                # Shutting down on purpose: the scheduler's and the client's complaints about the workers and
                # tasks going away are not news.
                _quiet_distributed()
            active.cancel(futures)
            raise
        finally:
            for k in todo:
                for stale in _frames.temp_files(paths[k]):  # a killed worker's half-written file
                    stale.unlink(missing_ok=True)
    finally:
        for thing in to_close:
            thing.close()
    return paths
