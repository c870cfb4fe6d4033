"""The live browser viewer: an HTTP server on loopback beside a Node's event loop.

* :mod:`ctroad.viewer.slots` — thread-safe hand-over between the node's thread and the
  server's threads (latest-value slots, the command slot, the latency ring);
* :mod:`ctroad.viewer.server` — the HTTP server (page, MJPEG stream, server-sent state
  events, commands), standard library only;
* :mod:`ctroad.viewer.page` — the page's HTML and JavaScript.

The node is ``nodes/viewer.py`` (``ctroad.nodes.viewer``); it alone touches the bus.
"""
