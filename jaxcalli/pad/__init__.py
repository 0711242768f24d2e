"""The handwriting pad: ``jaxcalli pad``, a local web page to write on, plan, see the ink and save.

* :mod:`~jaxcalli.pad.protocol`: the requests the page sends, validated like handwriting files;
* :mod:`~jaxcalli.pad.answer`: plans and simulated ink as JSON in the pad's own units;
* :mod:`~jaxcalli.pad.service`: planning, ink and saving, thread-safe, without the web;
* :mod:`~jaxcalli.pad.server`: the Starlette application and its guards (Host, token, sizes);
* :mod:`~jaxcalli.pad.cli`: the ``jaxcalli pad`` command;
* ``static/``: the page (HTML, JavaScript, CSS), served by the package itself (no CDN).

The server modules need the ``pad`` extra: ``pip install 'jaxcalli[pad]'``. See docs/pad.md.
"""
