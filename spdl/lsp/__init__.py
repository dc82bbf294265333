"""The spdl language server (``spdl lsp``), in stages:

* :mod:`~spdl.lsp.positions` — spdl's 1-based code-point spans ↔ LSP's 0-based UTF-16 positions;
* :mod:`~spdl.lsp.project` — open documents, which root compiles each, :func:`spdl.api.compile_source`;
* :mod:`~spdl.lsp.index` — declarations and uses of names, from the syntax trees of every file;
* :mod:`~spdl.lsp.features`, :mod:`~spdl.lsp.hover`, :mod:`~spdl.lsp.completion` — the answers;
* :mod:`~spdl.lsp.framing` — the stdio reader that drops a broken frame and resynchronises;
* :mod:`~spdl.lsp.server` — the pygls server that wires them to the protocol, checking in a worker thread.

It needs the ``lsp`` extra (pygls 2 and lsprotocol); nothing else in spdl imports it.
"""
