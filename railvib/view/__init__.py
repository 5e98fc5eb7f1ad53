"""The live view in the browser (``railvib view``): the state model (messages in, JSON out), the
HTTP + WebSocket server (standard library) and the static page. No rclpy here: ``nodes/view.py``
subscribes and feeds the state."""
