name: m
ï»¿þÿ
