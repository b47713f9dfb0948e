"""The model wing: case files, plants, designs, uncertainty boxes and the closed Lur'e loop,
assembled from them (no solver).
"""
