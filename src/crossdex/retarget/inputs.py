"""What a retarget net and its labels are built from (:func:`net_inputs`), keyed by
:func:`~crossdex.inputs.inputs_fingerprint`.

:func:`net_inputs` maps each input to its sha256: the hand's inputs (:func:`crossdex.inputs.hand_inputs`: its YAML
text, its arm+hand and hand URDFs), the GRAB eigengrasp file of ``k``; then ``k`` and the objective themselves. The
retargeting kinematics read link frames from the URDFs only, so mesh files are not inputs. A net's card and a
label set both record the fingerprint of these inputs; one built from other inputs is not reused.
"""

from __future__ import annotations

from crossdex.human.eigengrasp import grab_eigengrasp_file
from crossdex.inputs import changed_inputs, file_input_sha256, hand_inputs, inputs_fingerprint

__all__ = ["changed_inputs", "inputs_fingerprint", "net_inputs"]


def net_inputs(hand: str, k: int = 9, objective: str = "dexpilot") -> dict[str, str]:
    """Input -> sha256 of what a retarget net (and its labels) of ``hand`` depends on; ``k`` and ``objective``
    enter as themselves."""
    eigen = grab_eigengrasp_file(k)
    return hand_inputs(hand) | {f"eigengrasps/{eigen.name}": file_input_sha256(eigen, "eigengrasp file"),
                                "k": str(k), "objective": objective}
