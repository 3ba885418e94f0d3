"""The live page of onearm runs (``onearm serve``, ``onearm train --serve``): a Starlette
application reading only the run records on disk (:mod:`onearm.serve.state`), its page in
``static/`` (plain HTML, JavaScript and CSS, served by onearm itself; no network needed).
Needs the ``serve`` extra (starlette, uvicorn), never the simulator."""
