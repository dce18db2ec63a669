Results are being measured; see the issue tracker.
