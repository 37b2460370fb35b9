"""One small unit per rendering pass; each takes the ModernGL context it draws with."""
