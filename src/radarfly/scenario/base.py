"""The base model and the bounded number types that every scenario table shares.

:class:`StrictModel`: unknown keys are errors, NaN/inf are errors, assignment re-validates, and each field's
docstring is its documentation (``docs/scenario.md`` is generated from them by :mod:`radarfly.scenario.doc`).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

#: Largest magnitude accepted for a length in a scenario file, m. Anything larger is a unit mistake
#: (or 1e300) rather than a world: it would also overflow the (R/r)^4 radar law.
MAX_LENGTH_M = 1.0e6

Length = Annotated[float, Field(ge=-MAX_LENGTH_M, le=MAX_LENGTH_M)]
PositiveLength = Annotated[float, Field(gt=0.0, le=MAX_LENGTH_M)]
NonNegLength = Annotated[float, Field(ge=0.0, le=MAX_LENGTH_M)]


class StrictModel(BaseModel):
    """Base: unknown keys are errors, NaN/inf are errors, assignment re-validates."""

    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False, validate_assignment=True, use_attribute_docstrings=True
    )
