"""IntentReact common package: messages, codec, key expressions, Zenoh bus and service runtime."""
