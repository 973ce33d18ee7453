"""Self-filtering: the robot removes its own body from its room camera's depth image.

A robot in view of a camera would be perceived as an obstacle around its own start. Knowing its
own state, it masks the pixels its bodies cover: here from the camera's label image, where
`MultibodyPlant` labels each visual geometry with its body's index (the renderer draws the
robot where it is, as a real self filter renders the robot's model at its measured state).
Masked pixels become invalid depth (``inf``, as a pixel with no return).
"""

from __future__ import annotations

import numpy as np

from hoap_drake.errors import DataError


def body_render_labels(plant, scene_graph, model) -> np.ndarray:
    """The render labels (ints) of the perception geometries of `model`'s bodies."""
    inspector = scene_graph.model_inspector()
    labels = set()
    for index in plant.GetBodyIndices(model):
        for geometry in plant.GetVisualGeometriesForBody(plant.get_body(index)):
            props = inspector.GetPerceptionProperties(geometry)
            if props is not None and props.HasProperty("label", "id"):
                labels.add(int(props.GetProperty("label", "id")))
    return np.array(sorted(labels), dtype=int)


def mask_labels(depth: np.ndarray, labels: np.ndarray, excluded: np.ndarray,
                dilate: int = 1) -> np.ndarray:
    """`depth` (H x W, m) with every pixel whose label is in `excluded` set to ``inf``, the mask
    grown by `dilate` pixels (the body's silhouette edge mixes with the background)."""
    depth = np.asarray(depth, dtype=np.float32)
    labels = np.asarray(labels)
    if labels.shape != depth.shape:
        raise DataError(f"mask_labels: label image {labels.shape} and depth image "
                        f"{depth.shape} differ in size")
    mask = np.isin(labels, excluded)
    for _ in range(max(0, int(dilate))):
        grown = mask.copy()
        grown[1:] |= mask[:-1]
        grown[:-1] |= mask[1:]
        grown[:, 1:] |= mask[:, :-1]
        grown[:, :-1] |= mask[:, 1:]
        mask = grown
    out = depth.copy()
    out[mask] = np.inf
    return out
