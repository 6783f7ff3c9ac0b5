name: m
	phases: []
