"""Live segmentation tuning in the service (issue #17 item 4): the rig's own settings, what is
saved and restored across restarts, and the mask a viewer sees.

The rig's own settings are the pipeline's defaults with the rig config's ``[segmentation]``
over them.  The operator's settings are saved with the rig's name and the rig's own settings
then (:class:`~backend.service.operator_state.SavedSegmentation`), and restored only on that
rig while its own settings are still those: a changed rig config wins over an old tuning.

:func:`render_mask` draws a :class:`~backend.vision.tuning.MaskFrame` as a PNG for the viewer
that asked (on a worker thread of the request, never the loop's): ``mask`` is white objects on
black, one bit per pixel (the dashboard tints it itself for its overlay view); ``overlay`` a
translucent tint over the objects only, ready to lay over a frame (RGBA: about ten times the
encoding time, for tools).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

import cv2
import numpy as np
from pydantic import ValidationError

from backend.loop.contract import TunableSegmentation
from backend.service.operator_state import OperatorState, SavedSegmentation
from backend.vision.tuning import MaskFrame, SegmentationSettings

#: The overlay's tint (BGR) and opacity (0-255) over the objects.
TINT_BGR = (255, 80, 255)
TINT_ALPHA = 110
_DEFLATE = [cv2.IMWRITE_PNG_COMPRESSION, 3]
#: Per channel (B, G, R, A): 0 stays 0, an object pixel becomes the tint.
_TINT_LUTS = [
    np.where(np.arange(256) > 0, value, 0).astype(np.uint8) for value in (*TINT_BGR, TINT_ALPHA)
]


class MaskView(StrEnum):
    MASK = "mask"  # objects white on black, opaque
    OVERLAY = "overlay"  # objects tinted, the rest transparent (laid over the live frame)


def rig_segmentation(
    defaults: SegmentationSettings, overrides: dict[str, Any]
) -> SegmentationSettings:
    """The rig's own settings: the pipeline's ``defaults`` with the rig config's values."""
    try:
        return SegmentationSettings.model_validate(defaults.model_dump() | overrides)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise ValueError(f"the rig config's [segmentation] {where}: {first['msg']}") from exc


def restored_segmentation(
    state: OperatorState | None, rig: str, own: SegmentationSettings
) -> tuple[SegmentationSettings, str | None]:
    """The settings to start with, and why the saved ones were not restored (None: they were,
    or none were saved)."""
    saved = None if state is None else state.segmentation
    if saved is None:
        return own, None
    if saved.rig != rig:
        return own, f"segmentation settings not restored: they were tuned on rig {saved.rig}"
    if saved.rig_settings != own:
        return own, (
            "segmentation settings not restored: the rig's own changed since they were saved"
            f" (was {_brief(saved.rig_settings)}, now {_brief(own)})"
        )
    return saved.settings, None


def saved_segmentation(
    tunable: TunableSegmentation | None, rig: str, own: SegmentationSettings | None
) -> SavedSegmentation | None:
    """What the operator state keeps: the settings when they are not the rig's own."""
    if tunable is None or own is None:
        return None
    now = tunable.segmentation()
    return None if now == own else SavedSegmentation(settings=now, rig=rig, rig_settings=own)


def _brief(s: SegmentationSettings) -> str:
    return f"{s.polarity}, {s.method}, {s.threshold}, {s.min_area:g} px², g {s.grid} px"


def render_mask(frame: MaskFrame, width: int, height: int, view: MaskView) -> bytes:
    """``frame``'s mask at ``width`` × ``height`` [px] (the stream's size) as a PNG."""
    mask = cv2.resize(frame.mask, (width, height), interpolation=cv2.INTER_NEAREST)
    # OpenCV calls only (each lets go of the GIL): the loop's thread keeps running meanwhile
    if view is MaskView.MASK:  # one bit per pixel: ~2 ms and ~10 kB at 1024², 10× less than 8
        ok, png = cv2.imencode(".png", mask, [cv2.IMWRITE_PNG_BILEVEL, 1, *_DEFLATE])
    else:
        tinted = cv2.merge([cv2.LUT(mask, t) for t in _TINT_LUTS])
        ok, png = cv2.imencode(".png", tinted, _DEFLATE)
    if not ok:
        raise RuntimeError("PNG encoding of the mask failed")
    return png.tobytes()
