(figures pending)
