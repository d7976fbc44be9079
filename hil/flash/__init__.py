"""Flashing and parameters over UDS (ISO 14229) on ISO-TP (ISO 15765-2), python-can.

- :func:`hil.flash.client.flash_image`: flash an image, return once the drive runs it.
- :func:`hil.flash.params.write_params` / :func:`read_params`: parameters as DIDs.
- :mod:`hil.flash.errors`: one exception class (and exit code) per failure class.
"""
