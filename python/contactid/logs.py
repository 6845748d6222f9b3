"""The log pipeline of ``contactid estimate``, from Python: the same Rust code (crate ``contact-logs``), the
same options, the same output file.

    report = contactid.logs.estimate_mcap("sim.mcap", "estimates.mcap", torque_source="observer")
    print(report["estimated"], report["skipped"], report["accuracy"])
    for episode in contactid.logs.episodes("estimates.mcap"):
        print(episode["start_s"], episode["link"], episode["peak_force_n"])

Options are the command's long options with ``_`` for ``-`` (``no_tracking=True``, ``torque_sigma=[0.5] * 7``
or ``"0.5,0.5"``, ``package_path={"name": "dir"}``), parsed by the command's own parser; ``force=True``
replaces an existing output. What only the command line does with a report (``--summary``, ``--quiet``) is
not an option here: the episodes come back in the report, and from the output with ``episodes``.
"""

from contactid._core import check_estimate_options, episodes, estimate_mcap

__all__ = ["check_estimate_options", "episodes", "estimate_mcap"]
