"""Experiments: compare controller variants, ablate features, reproduce the paper's tables.

* :func:`compare` runs the same scenario (same noise seed, same plant) for each variant and
  tabulates the paper's indicators with the relative change against ``conventional``.
* :func:`ablate` switches each feature of the improved controller on alone over the
  conventional NMPC and off alone from the improved one (features beyond the paper are added to
  the improved one instead), so the table shows where each gain comes from.
* :func:`reproduce` runs paper-sim, field-noload, field-50kg and field-100kg and writes Tables
  3-6 with the paper's numbers beside ours (Markdown and CSV), the run logs and the figures.

Every file is written atomically into an :class:`~trackmpc.io.files.OutputFolder`: a folder that
holds results trackmpc wrote is refused unless ``overwrite=True`` (which removes exactly those
files, never a user's) or ``resume=True`` (which keeps them and skips finished work), so results
are never lost or silently replaced.

Modules: ``comparison`` (:func:`compare`, :class:`Comparison`, :func:`run_variant`),
``tables`` (the paper's numbers, :data:`PAPER_TABLES`, and our tables beside them),
``ablation`` (:func:`ablate`, :func:`ablation_json`) and ``reproduction`` (:func:`reproduce`,
:func:`prepare_output`); every name is importable from this package.
"""

# ``name as name``: public names that were never in ``__all__``, re-exported explicitly.
from trackmpc.analysis.experiments.ablation import AblationRow, ablate
from trackmpc.analysis.experiments.ablation import ablation_json as ablation_json
from trackmpc.analysis.experiments.comparison import Comparison, compare
from trackmpc.analysis.experiments.comparison import VariantResult as VariantResult
from trackmpc.analysis.experiments.comparison import run_variant as run_variant
from trackmpc.analysis.experiments.reproduction import QUICK_DURATION_S as QUICK_DURATION_S
from trackmpc.analysis.experiments.reproduction import REPRODUCE_SCENARIOS as REPRODUCE_SCENARIOS
from trackmpc.analysis.experiments.reproduction import REPRODUCE_VARIANTS as REPRODUCE_VARIANTS
from trackmpc.analysis.experiments.reproduction import ReproduceResult as ReproduceResult
from trackmpc.analysis.experiments.reproduction import prepare_output as prepare_output
from trackmpc.analysis.experiments.reproduction import reproduce
from trackmpc.analysis.experiments.tables import MEASURED_TABLES as MEASURED_TABLES
from trackmpc.analysis.experiments.tables import PAPER_TABLES
from trackmpc.analysis.experiments.tables import table_csv as table_csv
from trackmpc.analysis.experiments.tables import table_markdown as table_markdown
from trackmpc.analysis.experiments.tables import table_rows as table_rows
from trackmpc.errors import OutputExistsError

__all__ = [
    "AblationRow",
    "Comparison",
    "PAPER_TABLES",
    "OutputExistsError",
    "ablate",
    "compare",
    "reproduce",
]
