"""jumplab: jump-landing analysis for self-paced treadmills.

The library behind the ``jumplab`` command. One module per stage; all quantities SI
(m, s, kg, N, N·m, rad); see ``../shared/docs/model.md`` for the science.
"""

from pathlib import Path

__version__ = "0.1.0"

SCHEMA_DIR = Path(__file__).resolve().parent / "schemas"
"""JSON Schemas (manifests, MCAP messages, output tables, Foxglove channels), installed with the
package."""
